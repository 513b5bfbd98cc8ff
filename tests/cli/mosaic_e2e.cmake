# facadelab-cli synth sequence, then mosaic on its frames: exit 0, every output file exists,
# registration.json names every frame with a 3x3 homography, --json prints a parseable report.
include(${CMAKE_CURRENT_LIST_DIR}/cli_script.cmake)
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})
cli_run(0 "synth sequence" -q synth sequence --out ${WORK}/seq --seed 5)
cli_run(0 "mosaic" --json -q mosaic ${WORK}/seq/frames --out ${WORK}/out --seed 3)
set(out "${cli_out}")
cli_expect_files(${WORK}/out median.png mad.png mad.tiff mask.png coverage.png registration.json)
# --json report
string(JSON cmd GET "${out}" command)
string(JSON nframes LENGTH "${out}" frames)
if(NOT cmd STREQUAL "mosaic" OR NOT nframes EQUAL 18)
  message(FATAL_ERROR "bad --json report: ${out}")
endif()
# registration.json
file(READ ${WORK}/out/registration.json reg)
string(JSON ref GET "${reg}" reference)
string(JSON n LENGTH "${reg}" frames)
string(JSON name GET "${reg}" frames 0 name)
string(JSON nh LENGTH "${reg}" frames 0 H)
string(JSON inliers GET "${reg}" frames 3 inliers)
if(NOT ref EQUAL 8 OR NOT n EQUAL 18 OR NOT name STREQUAL "frame_000.png" OR NOT nh EQUAL 9
   OR inliers LESS 25)
  message(FATAL_ERROR "bad registration.json: reference ${ref}, ${n} frames, first ${name}, "
                      "${nh} H entries, ${inliers} inliers")
endif()
# A second run with the same seed writes the same registration (determinism end to end).
cli_run(0 "a second mosaic run" -q mosaic ${WORK}/seq/frames --out ${WORK}/out2 --seed 3)
file(READ ${WORK}/out2/registration.json reg2)
if(NOT reg STREQUAL reg2)
  message(FATAL_ERROR "a second run with the same seed differs")
endif()
# A list of files works as FRAMES too (here: 6 frames).
file(GLOB some ${WORK}/seq/frames/frame_00[0-5].png)
cli_run(0 "mosaic on a list of files" -q mosaic ${some} --out ${WORK}/out_list --threshold x84)
cli_expect_files(${WORK}/out_list median.png)
