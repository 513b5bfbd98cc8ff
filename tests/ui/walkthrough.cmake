# What the live walk-through (Xvfb + xdotool, session 5) tripped over, one test each
# (tests/ui/walkthrough_test.cpp): Ω drawn over the clean result, the stopped replay's count
# line, Plan Views / Correct Track greyed after a plan, Re-solve under another model than Find
# Windows, the Facade exports' names; and, fixed later, the Ω histogram below
# the fold, a stale mode-button hover, re-opening an image dropping hand edits.
facadelab_ui_test(ui_walkthrough_test SOURCES walkthrough_test.cpp
  TESTS cleanResultIsNotCoveredByOmega replayCountLineGoesWithTheReplay aerialActionsComeBackAfterAPlan
    resolveKeepsWhatFindWindowsFound facadeExportsAreNamedAfterTheImage
    omegaHistogramIsAboveTheFold modeButtonHoverGoesWithThePointer reopeningTheImageKeepsHandEdits)
