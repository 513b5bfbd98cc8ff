# A corrupt frame in the sequence: exit 1, "error: ..." naming the file, nothing written.
set(dir ${WORK}/corrupt)
file(REMOVE_RECURSE ${dir} ${WORK}/corrupt_out)
file(MAKE_DIRECTORY ${dir})
file(GLOB frames ${WORK}/seq/frames/*.png)
file(COPY ${frames} DESTINATION ${dir})
file(WRITE ${dir}/frame_005.png "this is not a PNG file")
execute_process(COMMAND ${CLI} -q mosaic ${dir} --out ${WORK}/corrupt_out
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 1)
  message(FATAL_ERROR "a corrupt frame should exit 1, got ${rc}: ${err}")
endif()
string(FIND "${err}" "error:" p1)
string(FIND "${err}" "frame_005.png" p2)
if(p1 EQUAL -1 OR p2 EQUAL -1)
  message(FATAL_ERROR "the error does not name the corrupt file: ${err}")
endif()
if(EXISTS ${WORK}/corrupt_out)
  message(FATAL_ERROR "an output directory was created despite the error")
endif()
file(GLOB leftovers ${WORK}/corrupt_out* ${WORK}/.corrupt_out*)
if(leftovers)
  message(FATAL_ERROR "temporary output left behind: ${leftovers}")
endif()
# A missing input: exit 1 naming it.
execute_process(COMMAND ${CLI} -q mosaic ${WORK}/no_such_folder --out ${WORK}/corrupt_out
                RESULT_VARIABLE rc ERROR_VARIABLE err)
string(FIND "${err}" "no_such_folder" p)
if(NOT rc EQUAL 1 OR p EQUAL -1 OR EXISTS ${WORK}/corrupt_out)
  message(FATAL_ERROR "a missing input should exit 1 naming it, got ${rc}: ${err}")
endif()
# Bad option values are usage errors (exit 2).
execute_process(COMMAND ${CLI} -q mosaic ${WORK}/seq/frames --out ${WORK}/corrupt_out --features sift
                RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 2 OR EXISTS ${WORK}/corrupt_out)
  message(FATAL_ERROR "--features sift should be bad usage (2), got ${rc}: ${err}")
endif()
# A reference frame that does not exist: usage error, nothing written.
execute_process(COMMAND ${CLI} -q mosaic ${WORK}/seq/frames --out ${WORK}/corrupt_out --reference 99
                RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 2 OR EXISTS ${WORK}/corrupt_out)
  message(FATAL_ERROR "--reference 99 should be bad usage (2), got ${rc}: ${err}")
endif()
