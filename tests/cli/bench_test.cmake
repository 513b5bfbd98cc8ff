# bench mosaic on a tiny sequence prints the stage table (and --json a report).
execute_process(COMMAND ${CLI} -q bench mosaic --frames 8 --width 300 --height 200 --repeat 1
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "bench mosaic failed (${rc}): ${err}")
endif()
foreach(row registration warping median total)
  string(FIND "${out}" "${row}" p)
  if(p EQUAL -1)
    message(FATAL_ERROR "bench table lacks '${row}':\n${out}")
  endif()
endforeach()
execute_process(COMMAND ${CLI} --json -q bench mosaic --frames 6 --width 300 --height 200 --repeat 1
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
string(JSON ms GET "${out}" configs 0 stages registration median_ms)
if(NOT rc EQUAL 0 OR ms LESS_EQUAL 0)
  message(FATAL_ERROR "bench --json report is wrong (${rc}): ${out} ${err}")
endif()
