# Facade workspace, semantics and lattice extras (ch. 5-6, editor): live Re-solve, inferred
# windows accept/reject, wall mask brush, scrub preview and export, NCC patch, brick grid,
# rectification — each through real widgets, with save/reload.
facadelab_ui_test(ui_facade_semantics_test SOURCES facade_semantics_test.cpp TESTS
  resolveShowsLiveChain inferredAcceptRejectSurvivesReload wallBrushStrokesOneUndoStep
  scrubPreviewSwipeAndExport scrubbedTextureSurvivesReopen nccPatchRunsNccTokenizer brickGridOverlay
  bricksOfAFacadeOnItsWall
  rectifyFourPointsAndAuto rectifiedSegmentAndComplete badSemanticsReportedClearly
  wallPriorKeptForItsFrame)
