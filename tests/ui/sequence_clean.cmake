# The Sequence workspace's clean step (ch. 4, editor part): Clean job, layers, mask brush,
# compare, export, project round trip.
facadelab_ui_test(ui_sequence_test SOURCES sequence_clean_test.cpp
  TESTS cleanRunsWithProgressPreviewAndBeatsMedian cleanCancelThenRunAgain
        maskBrushStrokeIsOneUndoStepAndFeedsClean cleanOptionsPanelChecksAndUndoes
        exportWritesTextureAndSidecarAtomically maskEditAndOptionsSurviveSaveAndRecovery
        cleanRefusesBadInput madHistogramThresholdEditsOmega
        likelihoodLayersShowTheEngineOutput rerunFromStage1KeepsPaintedOmega)
