# The walk-through's small bugs, one test each (tests/ui/polish_test.cpp: File menu twins, undo
# merge ids, the MAD threshold drag and label, Aerial ▸ Open Map's left-over state, the fit of a
# workspace first shown after the project opened), and the 3D Model workspace on screen under
# Xvfb (tests/ui/polish_gl_test.cpp).
facadelab_ui_test(ui_polish_test SOURCES polish_test.cpp
  TESTS fileMenuHasNoTwinEntries mergeIdsAreDistinct thresholdDragIsFineAndSurvivesClean
    openMapDropsThePreviousMapsState hiddenWorkspaceFitsWhenFirstShown
    modelTextureFollowsCleanWithoutUndoSteps referenceFrameNumberingMatchesTheSidecar sidecarNamesFollowOneRule
    saveDialogsRememberTheLastFolder droppingSeveralImagesOpensThemAsASequence demoProjectOpensTheCleanResult
    exportSubmenuCollectsEveryExport helpMenuHasDocsShortcutsAndAboutQt preferencesSetTheAutosaveInterval
    toolInstructionAndWrongGestureFeedback progressEtaFromThePace)
facadelab_ui_test(ui_polish_gl_test SOURCES polish_gl_test.cpp
  TESTS windowOnScreenMatchesItsPaintingIn3D modelViewPaintsItsWholeWidget
  XVFB)
# The Facade's walk-through bugs (tests/ui/polish_facade_test.cpp): Re-solve after hand edits
# never fans out, Scrub reports what it changed.
facadelab_ui_test(ui_polish_facade_test SOURCES polish_facade_test.cpp
  TESTS resolveAfterHandEditsNeverFansOut scrubReportsWhatChanged)
