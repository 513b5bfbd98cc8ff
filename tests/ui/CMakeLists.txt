# moc/rcc only where Qt code lives (not on the engine targets).
set(CMAKE_AUTOMOC ON)
set(CMAKE_AUTORCC ON)
# UI tests: QTest drives real widgets under the offscreen platform (no display needed).
add_executable(ui_test editor_test.cpp)
target_link_libraries(ui_test PRIVATE facadelab_ui facadelab::synth Qt6::Test
  opencv_imgcodecs opencv_imgproc)
target_include_directories(ui_test PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(ui_test PRIVATE FACADELAB_EDITOR_EXE="$<TARGET_FILE:facadelab>"
  FACADELAB_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(ui_test facadelab)  # the --screenshot test runs the editor binary
facadelab_warnings(ui_test)
# facadelab_ui_test(<exe> SOURCES a.cpp... TESTS fn1 fn2... [LIBS ...] [XVFB]): one more UI test
# executable, one ctest entry per QTest function, never two UI test processes at once.
# XVFB: the test needs a real X display with GL (the VTK view); it runs with the xcb platform
# and is skipped when no DISPLAY is set (the README's test command wraps ctest in xvfb-run).
function(facadelab_ui_test exe)
  cmake_parse_arguments(ARG "XVFB" "" "SOURCES;TESTS;LIBS" ${ARGN})
  add_executable(${exe} ${ARG_SOURCES})
  target_link_libraries(${exe} PRIVATE facadelab_ui facadelab::synth Qt6::Test
    opencv_imgcodecs opencv_imgproc ${ARG_LIBS})
  target_include_directories(${exe} PRIVATE ${PROJECT_SOURCE_DIR})
  # FACADELAB_SOURCE_DIR: the tests open samples/ of the source tree (ui_test_util.h).
  target_compile_definitions(${exe} PRIVATE FACADELAB_EDITOR_EXE="$<TARGET_FILE:facadelab>"
    FACADELAB_CLI_EXE="$<TARGET_FILE:facadelab-cli>" FACADELAB_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(${exe} facadelab facadelab-cli)
  facadelab_warnings(${exe})
  foreach(_t IN LISTS ARG_TESTS)
    add_test(NAME ui.${exe}.${_t} COMMAND ${exe} ${_t})
    if(ARG_XVFB)
      set(_env "QT_QPA_PLATFORM=xcb")
    else()
      set(_env "QT_QPA_PLATFORM=offscreen")
    endif()
    set_tests_properties(ui.${exe}.${_t} PROPERTIES ENVIRONMENT "${_env}" TIMEOUT 180 LABELS "ui"
      RESOURCE_LOCK facadelab_ui_app_data)
  endforeach()
endfunction()

# Every tests/ui/*.cmake adds its workspace's test executable with facadelab_ui_test (one file
# per workspace, so parallel work on workspaces never edits the same lines).
file(GLOB _ui_test_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(_f IN LISTS _ui_test_files)
  include(${_f})
endforeach()

# One ctest entry per test function, so ctest counts (and reruns) them one by one.
set(_ui_tests
  startsWithFourWorkspaces openSequenceAndRunMosaic viewZoomsAboutCursorAndReportsPixels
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
