# UI tests: QTest drives real widgets under the offscreen platform (no display needed).
add_executable(ui_test editor_test.cpp)
target_link_libraries(ui_test PRIVATE facadelab_ui facadelab::synth Qt6::Test
  opencv_imgcodecs opencv_imgproc)
target_include_directories(ui_test PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(ui_test PRIVATE FACADELAB_EDITOR_EXE="$<TARGET_FILE:facadelab>")
add_dependencies(ui_test facadelab)  # the --screenshot test runs the editor binary
facadelab_warnings(ui_test)
add_test(NAME ui.editor COMMAND ui_test)
set_tests_properties(ui.editor PROPERTIES
  ENVIRONMENT "QT_QPA_PLATFORM=offscreen" TIMEOUT 300 LABELS "ui")
