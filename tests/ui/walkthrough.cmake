# What the live walk-through (Xvfb + xdotool, session 5) tripped over, one test each
# (tests/ui/walkthrough_test.cpp): Ω drawn over the clean result, the stopped replay's count
# line, Plan Views / Correct Track greyed after a plan, Re-solve under another model than Find
# Windows, the Facade exports' names.
facadelab_ui_test(ui_walkthrough_test SOURCES walkthrough_test.cpp
  TESTS cleanResultIsNotCoveredByOmega replayCountLineGoesWithTheReplay aerialActionsComeBackAfterAPlan
    resolveKeepsWhatFindWindowsFound facadeExportsAreNamedAfterTheImage)
target_compile_definitions(ui_walkthrough_test PRIVATE FACADELAB_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
