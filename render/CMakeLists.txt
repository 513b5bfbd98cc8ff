# facadelab_model_scene: the 3D scene of the preview (VTK, Qt-free): the editor's 3D view
# (ui/views/model_view) and the CLI's `export-model --screenshot` / `bench model` share it.
# Below ui/ and usable by app/cli/ (the architecture test checks that it includes neither).
add_library(facadelab_model_scene STATIC model_scene.cpp model_scene.h)
add_library(facadelab::render ALIAS facadelab_model_scene)
target_include_directories(facadelab_model_scene PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(facadelab_model_scene PUBLIC facadelab::model opencv_core
  PRIVATE opencv_imgproc VTK::CommonCore VTK::CommonDataModel VTK::RenderingCore
          VTK::RenderingOpenGL2)
vtk_module_autoinit(TARGETS facadelab_model_scene MODULES VTK::RenderingCore VTK::RenderingOpenGL2)
facadelab_warnings(facadelab_model_scene)
