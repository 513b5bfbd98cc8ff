# Thin mains. CLI commands live in app/cli/, one file per command family.
file(GLOB _cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
add_library(facadelab_cli_commands STATIC ${_cli_sources})
target_include_directories(facadelab_cli_commands PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(facadelab_cli_commands PUBLIC
  facadelab::core facadelab::io facadelab::synth facadelab::mosaic facadelab::pipeline
  facadelab::aerial facadelab::lattice facadelab::model facadelab::grammar
  facadelab::semantics
  CLI11::CLI11 nlohmann_json::nlohmann_json)
facadelab_warnings(facadelab_cli_commands)
if(FACADELAB_BUILD_UI)
  # export-model --screenshot renders with VTK offscreen (the editor's Qt-free 3D scene).
  target_link_libraries(facadelab_cli_commands PRIVATE facadelab_model_scene)
  target_compile_definitions(facadelab_cli_commands PRIVATE FACADELAB_HAVE_VTK=1)
endif()

add_executable(facadelab-cli cli_main.cpp)
target_link_libraries(facadelab-cli PRIVATE facadelab_cli_commands facadelab::version)
facadelab_warnings(facadelab-cli)

if(FACADELAB_BUILD_UI)
  add_executable(facadelab editor_main.cpp)
  target_link_libraries(facadelab PRIVATE facadelab_ui facadelab::version)
  facadelab_warnings(facadelab)
endif()

# Install layout (GNUInstallDirs; `cpack -G DEB` packages exactly this, cmake/FacadelabPackaging.cmake).
install(TARGETS facadelab-cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR}
        FILES_MATCHING PATTERN "*.md")
# The sample project with its inputs (relative paths inside, so it opens from here).
install(DIRECTORY ${PROJECT_SOURCE_DIR}/samples/ DESTINATION ${CMAKE_INSTALL_DATADIR}/facadelab/samples)
if(FACADELAB_BUILD_UI)
  install(TARGETS facadelab RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(FILES ${PROJECT_SOURCE_DIR}/resources/facadelab.desktop
          DESTINATION ${CMAKE_INSTALL_DATADIR}/applications)
  install(FILES ${PROJECT_SOURCE_DIR}/resources/icons/facadelab.svg
          DESTINATION ${CMAKE_INSTALL_DATADIR}/icons/hicolor/scalable/apps)
  # The MIME type the .desktop entry names (application/x-facadelab, *.facadelab).
  install(FILES ${PROJECT_SOURCE_DIR}/resources/facadelab-mime.xml
          DESTINATION ${CMAKE_INSTALL_DATADIR}/mime/packages RENAME facadelab.xml)
endif()
# The learned window model and its fold models (engine/lattice/window_evidence.h finds
# share/facadelab/models/windows.onnx next to bin/).
install(DIRECTORY ${PROJECT_SOURCE_DIR}/resources/models/ DESTINATION share/facadelab/models
        FILES_MATCHING PATTERN "*.onnx" PATTERN "*.csv" PATTERN "README.md")
