# The Aerial workspace (thesis ch. 3): load a synthetic map, select a building by clicking it,
# plan, trace with the live particle cloud, edit a footprint with undo, bad inputs, save/reload
# and exports; route playback (marker + ray fan along the tour, buckets lighting up), drawing a
# footprint (undo, bow-tie refused); the live tracer's pause / step / resume / cancel buttons;
# the map offset of a multi-track trace set in the panel traces as `trace --map-offset` does.
facadelab_ui_test(ui_aerial_test SOURCES aerial_test.cpp
  TESTS planClickedBuilding traceCorrectsTrackWithLiveParticles footprintVertexEditUndo
        badInputsAreReported saveReloadKeepsPlanAndTraceAndExports
        routePlaybackMovesCameraAlongTour drawFootprintUndoAndBowTie
        tracerPauseStepResumeMatchesUninterrupted tracerCancelWhilePaused mapOffsetTracesLikeTheCli
  LIBS facadelab::aerial)
