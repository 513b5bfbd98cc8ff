# facadelab-cli eval trace --evidence learned --folds region:2 on a synthetic tile (synth aerial:
# PNG + world file + roads.geojson): the report names the region folds and the model of every
# region; with the same model in both regions the composite P is the tile model's P, so the
# traced numbers equal --folds tile; a missing model and an unknown scheme are clear errors.
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})
include(${CMAKE_CURRENT_LIST_DIR}/cli_script.cmake)
cli_run(0 "synth aerial" -q synth aerial --out ${WORK}/synth --seed 3)
file(MAKE_DIRECTORY ${WORK}/ds/tile)
foreach(f aerial.png aerial.pgw aerial.prj roads.geojson)
  file(COPY ${WORK}/synth/${f} DESTINATION ${WORK}/ds/tile)
endforeach()
foreach(folds tile region:2)
  cli_run(0 "eval trace --folds ${folds}" --json -q eval trace --dataset ${WORK}/ds --evidence learned
          --folds ${folds} --road-model ${MODEL} --routes-per-line 1 --particles 200)
  set(out "${cli_out}")
  string(JSON got GET "${out}" folds)
  string(JSON n GET "${out}" tracks)
  string(JSON ev GET "${out}" tiles 0 evidence)
  string(JSON traced GET "${out}" traced mean_m)
  if(NOT got STREQUAL "${folds}" OR n LESS 1)
    message(FATAL_ERROR "bad eval trace report (--folds ${folds}): ${out}")
  endif()
  set(traced_${folds} "${traced}")
  message(STATUS "eval trace --folds ${folds}: ${n} tracks, traced mean ${traced} m, evidence ${ev}")
endforeach()
string(FIND "${ev}" "region:2 folds:" at)
if(NOT at EQUAL 0)
  message(FATAL_ERROR "--folds region:2 did not use region models: ${ev}")
endif()
if(NOT traced_tile STREQUAL traced_region:2)
  message(FATAL_ERROR "one model in both regions must trace as the tile model: ${traced_tile} vs ${traced_region:2}")
endif()
execute_process(COMMAND ${CLI} -q eval trace --dataset ${WORK}/ds --evidence learned --folds region:2
                        --road-model ${WORK}/none_{tile}.onnx --routes-per-line 1
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(rc EQUAL 0 OR NOT err MATCHES "none_tile.onnx")
  message(FATAL_ERROR "a missing road model must be an error naming it (${rc}): ${err}")
endif()
execute_process(COMMAND ${CLI} -q eval trace --dataset ${WORK}/ds --evidence learned --folds region:3
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(rc EQUAL 0 OR NOT err MATCHES "region:3")
  message(FATAL_ERROR "--folds region:3 must be rejected (${rc}): ${err}")
endif()
