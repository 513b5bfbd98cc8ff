find_package(GTest REQUIRED)
include(GoogleTest)

add_subdirectory(engine)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/cli/CMakeLists.txt)
  add_subdirectory(cli)
endif()
if(FACADELAB_BUILD_UI AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/ui/CMakeLists.txt)
  add_subdirectory(ui)
endif()

# Architecture: engine/ includes no Qt or VTK header; no binary links Qt5.
add_test(NAME architecture.engine_has_no_qt_or_vtk
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DCHECK=qt_vtk -P ${CMAKE_CURRENT_SOURCE_DIR}/check_includes.cmake)
# Layers: engine/ includes nothing above it, render/ (the Qt-free 3D scene) no ui/ or Qt, the
# CLI (app/cli/) no ui/.
add_test(NAME architecture.layers_include_only_below
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DCHECK=layers -P ${CMAKE_CURRENT_SOURCE_DIR}/check_includes.cmake)
set(_binaries $<TARGET_FILE:facadelab-cli>)
if(FACADELAB_BUILD_UI)
  list(APPEND _binaries $<TARGET_FILE:facadelab>)
endif()
add_test(NAME architecture.no_binary_links_qt5
  COMMAND ${CMAKE_COMMAND} "-DBINARIES=${_binaries}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/check_no_qt5.cmake)

# The editor answers --version and --help without any display (a cmake script: no Qt in the
# test process, DISPLAY unset).
if(FACADELAB_BUILD_UI)
  add_test(NAME app.editor_version_and_help_without_display
    COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:facadelab> -DNAME=facadelab
            -DVERSION=${PROJECT_VERSION} -DHELP=1
            -P ${CMAKE_CURRENT_SOURCE_DIR}/cli/version_test.cmake)
endif()

# A global Qt scale below 1 is refused (drawn at 1, with a warning).
if(FACADELAB_BUILD_UI)
  add_test(NAME app.editor_scale_below_one_is_drawn_at_one
    COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:facadelab> -DOUT=${CMAKE_CURRENT_BINARY_DIR}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/cli/editor_scale_test.cmake)
endif()

# The install tree (what `cpack -G DEB` packages): binaries, .desktop, icon, MIME XML, samples.
set(_ui_flag 0)
if(FACADELAB_BUILD_UI)
  set(_ui_flag 1)
endif()
add_test(NAME app.install_tree_has_package_contents
  COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR}
          -DSTAGE=${CMAKE_CURRENT_BINARY_DIR}/install-stage -DUI=${_ui_flag}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/install_test.cmake)
