# The Model (3D) workspace: the VTK view under a real GL context (Xvfb + Mesa llvmpipe), the
# 4-point texture placement tool, the CLI's offscreen --screenshot and export re-imports
# through VTK's readers.
facadelab_ui_test(ui_model_test SOURCES model_view_test.cpp
  TESTS rendersTexturedBuilding workspaceTexturesFootprintsAndTogglesMedian
    cornerToolDragIsOneUndoStepAndUpdates3D planCamerasAreDrawnAsFrustums
    cliScreenshotAndExportsReimport reparentAndDeleteWithoutErrors
    clickInViewPicksFacadeAndAssignsThere textureAssignmentsRoundTripThroughTheProject
    projectTexturesDecodeOffTheGuiThread oneFileOnTwoFacadesIsOneTextureAndFollowsTheFile
    assignTextureInBackgroundIsOneUndoStep
  LIBS facadelab::model VTK::CommonCore VTK::CommonDataModel VTK::IOGeometry VTK::IOImport
  XVFB)
