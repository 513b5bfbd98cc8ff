# CLI end-to-end tests: run the real facadelab-cli binary on a synthetic sequence.
set(_cli $<TARGET_FILE:facadelab-cli>)
set(_work ${CMAKE_CURRENT_BINARY_DIR}/work)
# Timeouts of the tests that run whole jobs: ASan+UBSan makes them ~5-10x slower.
set(_job_timeout 120)
if(FACADELAB_SANITIZE)
  set(_job_timeout 900)
endif()

add_test(NAME cli.help_lists_subcommands
  COMMAND ${CMAKE_COMMAND} -DCLI=${_cli} -P ${CMAKE_CURRENT_SOURCE_DIR}/help_test.cmake)

# --version prints the version of project(VERSION ...) (CLI11's version exception is not swallowed).
add_test(NAME cli.version_from_cmake
  COMMAND ${CMAKE_COMMAND} -DEXE=${_cli} -DNAME=facadelab-cli -DVERSION=${PROJECT_VERSION}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/version_test.cmake)

# synth sequence -> mosaic: files exist, registration.json / --json are well-formed.
add_test(NAME cli.synth_then_mosaic
  COMMAND ${CMAKE_COMMAND} -DCLI=${_cli} -DWORK=${_work}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/mosaic_e2e.cmake)
set_tests_properties(cli.synth_then_mosaic PROPERTIES FIXTURES_SETUP cli_mosaic
  TIMEOUT ${_job_timeout})

# A second tool checks the content: median.png against truth/facade.png, mask vs occlusion.
add_executable(cli_output_test cli_output_test.cpp)
target_link_libraries(cli_output_test PRIVATE nlohmann_json::nlohmann_json
  opencv_core opencv_imgproc opencv_imgcodecs GTest::gtest GTest::gtest_main)
target_include_directories(cli_output_test PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(cli_output_test PRIVATE FACADELAB_CLI_WORK="${_work}")
facadelab_warnings(cli_output_test)
add_test(NAME cli.mosaic_outputs_match_truth COMMAND cli_output_test)
set_tests_properties(cli.mosaic_outputs_match_truth PROPERTIES FIXTURES_REQUIRED cli_mosaic)

# eval sequence --mosaic-only on a synthetic walk (WALK/images/), with and without the plane
# alignment and the tolerant MAD.
add_test(NAME cli.eval_sequence_mosaic_only
  COMMAND ${CMAKE_COMMAND} -DCLI=${_cli} -DWORK=${CMAKE_CURRENT_BINARY_DIR}/work_eval_sequence
          -P ${CMAKE_CURRENT_SOURCE_DIR}/eval_sequence_e2e.cmake)
set_tests_properties(cli.eval_sequence_mosaic_only PROPERTIES TIMEOUT ${_job_timeout})

# A corrupt frame: exit 1, the message names the file, no output directory is created.
add_test(NAME cli.mosaic_corrupt_frame
  COMMAND ${CMAKE_COMMAND} -DCLI=${_cli} -DWORK=${_work}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/mosaic_bad_input.cmake)
set_tests_properties(cli.mosaic_corrupt_frame PROPERTIES FIXTURES_REQUIRED cli_mosaic)

# clean (ch. 4): outputs, report/registration JSON, corrupt and too-short sequences.
add_test(NAME cli.clean_e2e
  COMMAND ${CMAKE_COMMAND} -DCLI=${_cli} -DWORK=${_work}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/clean_e2e.cmake)
set_tests_properties(cli.clean_e2e PROPERTIES FIXTURES_REQUIRED cli_mosaic TIMEOUT 300)

# bricks (§5.2): periods on the wall mask of a brick facade, bad masks.
add_test(NAME cli.bricks_e2e
  COMMAND ${CMAKE_COMMAND} -DCLI=${_cli} -DWORK=${_work}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/bricks_e2e.cmake)
set_tests_properties(cli.bricks_e2e PROPERTIES TIMEOUT ${_job_timeout})

add_test(NAME cli.bench_mosaic_small
  COMMAND ${CMAKE_COMMAND} -DCLI=${_cli} -P ${CMAKE_CURRENT_SOURCE_DIR}/bench_test.cmake)
set_tests_properties(cli.bench_mosaic_small PROPERTIES TIMEOUT ${_job_timeout})

add_test(NAME cli.bench_clean_stage2_small
  COMMAND ${CMAKE_COMMAND} -DCLI=${_cli} -P ${CMAKE_CURRENT_SOURCE_DIR}/bench_clean_test.cmake)
set_tests_properties(cli.bench_clean_stage2_small PROPERTIES TIMEOUT ${_job_timeout})

add_test(NAME cli.bench_all_quick
  COMMAND ${CMAKE_COMMAND} -DCLI=${_cli} -P ${CMAKE_CURRENT_SOURCE_DIR}/bench_all_test.cmake)
set_tests_properties(cli.bench_all_quick PROPERTIES TIMEOUT ${_job_timeout})

# synth facade -> segment / complete / scrub, and their bad-input handling.
add_test(NAME cli.semantics_segment_complete_scrub
  COMMAND ${CMAKE_COMMAND} -DCLI=${_cli} -DWORK=${_work}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/semantics_e2e.cmake)
set_tests_properties(cli.semantics_segment_complete_scrub PROPERTIES TIMEOUT 300)

# facade (ch. 6 in one go): outputs checked against the synth truth by a second tool.
add_executable(facade_cli_test facade_cli_test.cpp)
target_link_libraries(facade_cli_test PRIVATE nlohmann_json::nlohmann_json
  opencv_core opencv_imgproc opencv_imgcodecs GTest::gtest GTest::gtest_main)
target_compile_definitions(facade_cli_test PRIVATE FACADELAB_CLI_WORK="${_work}"
  FACADELAB_CLI="$<TARGET_FILE:facadelab-cli>")
add_dependencies(facade_cli_test facadelab-cli)
target_include_directories(facade_cli_test PRIVATE ${PROJECT_SOURCE_DIR})
facadelab_warnings(facade_cli_test)
add_test(NAME cli.facade_e2e COMMAND facade_cli_test)
set_tests_properties(cli.facade_e2e PROPERTIES TIMEOUT 600)

# plan / trace outputs read back with GDAL/OGR (RFC 7946 GeoJSON, GeoTIFF with its CRS inside).
add_executable(aerial_gis_cli_test aerial_gis_cli_test.cpp)
target_link_libraries(aerial_gis_cli_test PRIVATE nlohmann_json::nlohmann_json GDAL::GDAL
  GTest::gtest GTest::gtest_main)
target_compile_definitions(aerial_gis_cli_test PRIVATE FACADELAB_CLI_WORK="${_work}"
  FACADELAB_CLI="$<TARGET_FILE:facadelab-cli>")
add_dependencies(aerial_gis_cli_test facadelab-cli)
facadelab_warnings(aerial_gis_cli_test)
add_test(NAME cli.gis_outputs_land_on_inputs COMMAND aerial_gis_cli_test)
set_tests_properties(cli.gis_outputs_land_on_inputs PROPERTIES TIMEOUT ${_job_timeout})

# lattice with the learned window evidence: the shipped model on samples/facade, --evidence
# none and a missing model (the thesis's path), an image without windows (never refused).
add_executable(lattice_cli_test lattice_cli_test.cpp)
target_link_libraries(lattice_cli_test PRIVATE nlohmann_json::nlohmann_json
  opencv_core opencv_imgcodecs GTest::gtest GTest::gtest_main)
target_compile_definitions(lattice_cli_test PRIVATE FACADELAB_CLI_WORK="${_work}"
  FACADELAB_CLI="$<TARGET_FILE:facadelab-cli>" FACADELAB_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(lattice_cli_test facadelab-cli)
target_include_directories(lattice_cli_test PRIVATE ${PROJECT_SOURCE_DIR})
facadelab_warnings(lattice_cli_test)
add_test(NAME cli.lattice_evidence COMMAND lattice_cli_test)
set_tests_properties(cli.lattice_evidence PROPERTIES TIMEOUT 300)

# eval trace's spatial folds of the learned road evidence (--folds region:2) on a synthetic tile.
add_test(NAME cli.eval_trace_folds
  COMMAND ${CMAKE_COMMAND} -DCLI=${_cli} -DWORK=${_work}/eval_trace_folds
          -DMODEL=${PROJECT_SOURCE_DIR}/resources/models/roads.onnx
          -P ${CMAKE_CURRENT_SOURCE_DIR}/eval_trace_folds.cmake)
set_tests_properties(cli.eval_trace_folds PROPERTIES TIMEOUT ${_job_timeout})
