# moc/rcc only where Qt code lives (not on the engine targets).
set(CMAKE_AUTOMOC ON)
set(CMAKE_AUTORCC ON)
# facadelab_ui: the editor (documents, commands, views, panels, jobs, main window).
# The only place with QObject; the engine is linked as plain C++ libraries.
file(GLOB_RECURSE _ui_sources CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/*.h)
add_library(facadelab_ui STATIC ${_ui_sources} ${PROJECT_SOURCE_DIR}/resources/facadelab.qrc)
add_library(facadelab::ui ALIAS facadelab_ui)
target_include_directories(facadelab_ui PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(facadelab_ui
  PUBLIC Qt6::Core Qt6::Gui Qt6::Widgets Qt6::Concurrent
         facadelab::core facadelab::io facadelab::pipeline opencv_core
         # every workspace's engine modules (one line each, so workspaces do not collide here)
         facadelab::mosaic
         facadelab::inpaint
         facadelab::lattice
         facadelab::grammar
         facadelab::semantics
         facadelab::aerial
         facadelab::model
  PRIVATE opencv_imgproc)
# VTK for the 3D view (ui/views only): PRIVATE, no VTK types in public headers. Never
# VTK::GUISupportQt (Qt5 on Debian); ui/views/vtk_view.* is our Qt6 adapter.
target_link_libraries(facadelab_ui PRIVATE facadelab_model_scene VTK::CommonCore
  VTK::CommonDataModel VTK::RenderingCore VTK::RenderingOpenGL2 VTK::InteractionStyle)
vtk_module_autoinit(TARGETS facadelab_ui MODULES VTK::RenderingCore VTK::RenderingOpenGL2
  VTK::InteractionStyle)
target_compile_definitions(facadelab_ui PUBLIC QT_NO_KEYWORDS)
# facadelab_version.h: FACADELAB_VERSION, generated from project(VERSION) (top-level CMakeLists.txt).
target_link_libraries(facadelab_ui PUBLIC facadelab::version)
facadelab_warnings(facadelab_ui)
