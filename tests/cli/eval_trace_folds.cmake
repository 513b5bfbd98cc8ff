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
# Map registration to the GPS (default 3 rounds): the report gives the offset per tile; with
# --register-map 0 the map stays as it is (offset 0); trace --map-offset moves the map and
# says so, and wants exactly two numbers.
execute_process(COMMAND ${CLI} --json -q eval trace --dataset ${WORK}/ds --evidence learned
                        --road-model ${MODEL} --routes-per-line 1 --particles 200 --register-map 0
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "eval trace --register-map 0 failed (${rc}): ${err}")
endif()
string(JSON ox GET "${out}" tiles 0 map_registration offset_m 0)
string(JSON rounds GET "${out}" tiles 0 map_registration rounds)
if(NOT rounds EQUAL 0 OR NOT ox STREQUAL "0.0")
  message(FATAL_ERROR "--register-map 0 must keep the map (rounds ${rounds}, offset ${ox})")
endif()
# (the per-track fallback off: roads.onnx is not sure of the synthetic roads, and a track that
# fell back carries no information about the map's offset)
execute_process(COMMAND ${CLI} --json -q eval trace --dataset ${WORK}/ds --evidence learned
                        --road-model ${MODEL} --routes-per-line 1 --particles 200
                        --track-min-gain -100
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
string(JSON rounds GET "${out}" tiles 0 map_registration rounds)
string(JSON ntr GET "${out}" tiles 0 map_registration tracks)
if(NOT rc EQUAL 0 OR NOT rounds EQUAL 3 OR ntr LESS 1)
  message(FATAL_ERROR "default map registration: rounds ${rounds}, tracks ${ntr} (${rc}): ${err}")
endif()
string(JSON reg GET "${out}" tiles 0 map_registration)
message(STATUS "map registration on the synthetic tile: ${reg}")
execute_process(COMMAND ${CLI} --json -q trace --aerial ${WORK}/synth/aerial.png
                        --gps ${WORK}/synth/gps.gpx --particles 200 --map-offset 1.5 -0.5
                        --out ${WORK}/trace_offset
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "trace --map-offset failed (${rc}): ${err}")
endif()
string(JSON mx GET "${out}" map_offset_m 0)
string(JSON my GET "${out}" map_offset_m 1)
if(NOT mx STREQUAL "1.5" OR NOT my STREQUAL "-0.5")
  message(FATAL_ERROR "trace report must give the map offset: ${mx}, ${my}")
endif()
execute_process(COMMAND ${CLI} -q trace --aerial ${WORK}/synth/aerial.png --gps ${WORK}/synth/gps.gpx
                        --map-offset 1.5 --out ${WORK}/trace_offset2
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(rc EQUAL 0)
  message(FATAL_ERROR "trace --map-offset with one number must be an error")
endif()
# trace with several tracks of one map registers the map to all of their GPS (as eval trace
# does). The map's world file is moved 3 m north (across the synthetic route's long east-west
# legs), so its roads lie 3 m north of where the GPS and the truth are: one track traces onto
# the misregistered roads; three tracks register the map back (offset about -3 m north; a wide
# prior, since three copies of one track are three observations of one bias) and trace closer
# to the truth. Every track gets its own folder.
cli_run(0 "synth aerial (registration)" -q synth aerial --out ${WORK}/reg --seed 4 --gps-sigma 3)
file(STRINGS ${WORK}/reg/aerial.pgw pgw)
list(GET pgw 5 x0)
if(NOT x0 MATCHES "^([0-9]+)(\\.[0-9]*)?$")
  message(FATAL_ERROR "unexpected world file origin: ${x0}")
endif()
math(EXPR xi "${CMAKE_MATCH_1} + 3")
list(REMOVE_AT pgw 5)
list(INSERT pgw 5 "${xi}${CMAKE_MATCH_2}")
file(MAKE_DIRECTORY ${WORK}/reg/shifted)
file(COPY ${WORK}/reg/aerial.png ${WORK}/reg/aerial.prj DESTINATION ${WORK}/reg/shifted)
string(REPLACE ";" "\n" pgw "${pgw}")
file(WRITE ${WORK}/reg/shifted/aerial.pgw "${pgw}\n")
file(COPY ${WORK}/reg/gps.gpx DESTINATION ${WORK}/reg/b)
set(map ${WORK}/reg/shifted/aerial.png)
set(truth ${WORK}/reg/truth_track.gpx)
cli_run(0 "trace one track" --json -q trace --aerial ${map} --gps ${WORK}/reg/gps.gpx --truth ${truth}
        --particles 300 --out ${WORK}/reg/one)
string(JSON e1 GET "${cli_out}" mean_error_to_truth_m)
string(JSON note GET "${cli_out}" map_registration_note)
cli_run(0 "trace three tracks" --json -q trace --aerial ${map} --gps ${WORK}/reg/gps.gpx
        ${WORK}/reg/gps.gpx ${WORK}/reg/b/gps.gpx --truth ${truth} ${truth} ${truth}
        --register-prior 10 --particles 300 --out ${WORK}/reg/three)
set(out "${cli_out}")
string(JSON n GET "${out}" tracks)
string(JSON oy GET "${out}" map_registration offset_m 1)
string(JSON e3 GET "${out}" per_track 0 mean_error_to_truth_m)
string(JSON f1 GET "${out}" per_track 1 folder)
string(JSON f2 GET "${out}" per_track 2 folder)
message(STATUS "trace, map 3 m north: one track ${e1} m to truth; three tracks: map offset ${oy} N, ${e3} m")
if(NOT n EQUAL 3 OR NOT f1 STREQUAL "gps_2" OR NOT f2 STREQUAL "gps_3")
  message(FATAL_ERROR "three tracks need three unique folders: ${out}")
endif()
foreach(d gps gps_2 gps_3)
  foreach(f traced.gpx traced.geojson report.json)
    if(NOT EXISTS ${WORK}/reg/three/${d}/${f})
      message(FATAL_ERROR "missing ${d}/${f}")
    endif()
  endforeach()
endforeach()
if(oy GREATER -1.5 OR oy LESS -4.5)
  message(FATAL_ERROR "the registration must find the map about 3 m north (offset ${oy})")
endif()
if(NOT e3 LESS e1)
  message(FATAL_ERROR "registered traces must be closer to the truth: ${e3} vs ${e1} m")
endif()
if(NOT note MATCHES "one track")
  message(FATAL_ERROR "one track must say that it registers nothing: ${note}")
endif()
execute_process(COMMAND ${CLI} -q trace --aerial ${map} --gps ${WORK}/reg/gps.gpx ${WORK}/reg/gps.gpx
                        --truth ${truth} --out ${WORK}/reg/bad
                RESULT_VARIABLE rc OUTPUT_VARIABLE o ERROR_VARIABLE err)
if(rc EQUAL 0 OR NOT err MATCHES "truth")
  message(FATAL_ERROR "--truth must come once per --gps (${rc}): ${err}")
endif()
