# Facade workspace (ch. 5-6, editor): lattice discovery and editing tools, re-solve, split
# grammar parse and split editing, project round trip, exports, bad input.
facadelab_ui_test(ui_facade_test SOURCES facade_test.cpp TESTS
  findWindowsOverlayAndUndo dragCornerMovesQuadOneUndoStep removeAndPinEdgesThenResolve
  addAndDeleteNode parseDragSplitLockAndReparse splitEditorAddsAndRemovesSplits saveReloadAutosaveAndExport
  blankWallAndNoImageReportClearly cancelFindWindowsLeavesDocument edgeCoverageOptionRanksAndPersists
  findWindowsUsesLearnedEvidence)
