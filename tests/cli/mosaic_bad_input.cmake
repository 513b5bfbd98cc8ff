# A corrupt frame in the sequence: exit 1, "error: ..." naming the file, nothing written.
include(${CMAKE_CURRENT_LIST_DIR}/cli_script.cmake)
set(dir ${WORK}/corrupt)
file(REMOVE_RECURSE ${WORK}/corrupt_out)
frames_with_corrupt_one(${dir} frame_005.png)
cli_refuses(1 "frame_005.png" ${WORK}/corrupt_out "a corrupt frame" -q mosaic ${dir} --out ${WORK}/corrupt_out)
string(FIND "${cli_err}" "error:" p1)
if(p1 EQUAL -1)
  message(FATAL_ERROR "the error is not an 'error:' line: ${cli_err}")
endif()
file(GLOB leftovers ${WORK}/corrupt_out* ${WORK}/.corrupt_out*)
if(leftovers)
  message(FATAL_ERROR "temporary output left behind: ${leftovers}")
endif()
# A missing input: exit 1 naming it.
cli_refuses(1 "no_such_folder" ${WORK}/corrupt_out "a missing input"
            -q mosaic ${WORK}/no_such_folder --out ${WORK}/corrupt_out)
# Bad option values are usage errors (exit 2).
cli_refuses(2 "" ${WORK}/corrupt_out "--features sift"
            -q mosaic ${WORK}/seq/frames --out ${WORK}/corrupt_out --features sift)
# A reference frame that does not exist: usage error, nothing written.
cli_refuses(2 "" ${WORK}/corrupt_out "--reference 99"
            -q mosaic ${WORK}/seq/frames --out ${WORK}/corrupt_out --reference 99)
# A frame of another building in the middle (issue: real sequences): it is dropped with a
# warning naming it and its reason, the rest is mosaicked, registration.json lists it.
set(dir ${WORK}/foreign)
file(REMOVE_RECURSE ${dir} ${WORK}/foreign_seq ${WORK}/foreign_out)
file(MAKE_DIRECTORY ${dir})
cli_run(0 "synth sequence" -q synth sequence --out ${WORK}/foreign_seq --seed 41 --frames 4)
file(GLOB frames ${WORK}/seq/frames/*.png)
file(COPY ${frames} DESTINATION ${dir})
file(COPY_FILE ${WORK}/foreign_seq/frames/frame_002.png ${dir}/frame_011.png)
# Dropped, not a failed mosaic.
cli_run(0 "a mosaic with a foreign frame" mosaic ${dir} --out ${WORK}/foreign_out --no-bundle-adjust)
string(FIND "${cli_err}" "warning: dropped frame 11 (frame_011.png)" pw)
if(pw EQUAL -1)
  message(FATAL_ERROR "no warning naming the dropped frame: ${cli_err}")
endif()
file(READ ${WORK}/foreign_out/registration.json reg)
string(JSON nd LENGTH "${reg}" dropped_frames)
string(JSON di GET "${reg}" dropped_frames 0 index)
string(JSON dr GET "${reg}" dropped_frames 0 reason)
string(JSON nf LENGTH "${reg}" frames)
if(NOT nd EQUAL 1 OR NOT di EQUAL 11 OR NOT nf EQUAL 17 OR dr STREQUAL "")
  message(FATAL_ERROR "registration.json should list frame 11 as dropped and 17 frames: ${nd} ${di} ${nf} '${dr}'")
endif()
