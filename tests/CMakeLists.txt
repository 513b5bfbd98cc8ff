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
          -P ${CMAKE_CURRENT_SOURCE_DIR}/check_engine_headers.cmake)
set(_binaries $<TARGET_FILE:facadelab-cli>)
if(FACADELAB_BUILD_UI)
  list(APPEND _binaries $<TARGET_FILE:facadelab>)
endif()
add_test(NAME architecture.no_binary_links_qt5
  COMMAND ${CMAKE_COMMAND} "-DBINARIES=${_binaries}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/check_no_qt5.cmake)
