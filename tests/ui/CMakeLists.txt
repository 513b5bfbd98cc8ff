# moc/rcc only where Qt code lives (not on the engine targets).
set(CMAKE_AUTOMOC ON)
set(CMAKE_AUTORCC ON)
# UI tests: QTest drives real widgets under the offscreen platform (no display needed).
add_executable(ui_test editor_test.cpp)
target_link_libraries(ui_test PRIVATE facadelab_ui facadelab::synth Qt6::Test
  opencv_imgcodecs opencv_imgproc)
target_include_directories(ui_test PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(ui_test PRIVATE FACADELAB_EDITOR_EXE="$<TARGET_FILE:facadelab>")
add_dependencies(ui_test facadelab)  # the --screenshot test runs the editor binary
facadelab_warnings(ui_test)
# One ctest entry per test function, so ctest counts (and reruns) them one by one.
set(_ui_tests
  startsWithThreeWorkspaces openSequenceAndRunMosaic viewZoomsAboutCursorAndReportsPixels
  cancelMosaicWithCancelButton cancelStopsWorkerAndShowsPreview undoRedoFrameExclusionAndMosaic
  saveReloadRoundTrip projectWithOnlyAFolderListsItsFrames autosaveThenCrashOffersRecovery untitledAutosaveIsRecoveredAtStart
  settingsRestoreWorkspaceAndRecentFiles failedJobShowsErrorAndKeepsDocument
  dropFolderAndImage keyboardShortcutsRunAndCancel screenshotCommandWritesPng)
foreach(_t IN LISTS _ui_tests)
  add_test(NAME ui.editor.${_t} COMMAND ui_test ${_t})
  set_tests_properties(ui.editor.${_t} PROPERTIES
    ENVIRONMENT "QT_QPA_PLATFORM=offscreen" TIMEOUT 120 LABELS "ui"
    # Every process shares the untitled-project autosave in the (test-mode) app data folder and
    # initTestCase clears it: never run two of these at once (ctest -j2 did, and a recovery
    # test lost its autosave to another process's start).
    RESOURCE_LOCK facadelab_ui_app_data)
endforeach()
