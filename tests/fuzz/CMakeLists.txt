# Fuzz targets for every parser and loader that takes user files (a bad file is an error, never a crash).
#
# Every build (gcc included): fuzz_<name>_replay runs the target's LLVMFuzzerTestOneInput over
# seeds/<name>/ and regressions/<name>/ as the ctest test fuzz.<name>.replay (label "fuzz").
# FACADELAB_FUZZ=ON (clang): also fuzz_<name>, the libFuzzer binary; scripts/fuzz.sh runs them.
set(_fuzz_dir ${CMAKE_CURRENT_SOURCE_DIR})

function(facadelab_fuzz_target name)
  cmake_parse_arguments(ARG "" "MAX_ALLOC_MB" "LIBS" ${ARGN})
  set(_src ${_fuzz_dir}/${name}_fuzz.cpp)
  add_executable(fuzz_${name}_replay ${_src} ${_fuzz_dir}/replay_main.cpp)
  target_link_libraries(fuzz_${name}_replay PRIVATE ${ARG_LIBS})
  facadelab_warnings(fuzz_${name}_replay)
  add_test(NAME fuzz.${name}.replay
    COMMAND fuzz_${name}_replay ${_fuzz_dir}/seeds/${name} ${_fuzz_dir}/regressions/${name})
  set_tests_properties(fuzz.${name}.replay PROPERTIES LABELS fuzz TIMEOUT 300)
  if(ARG_MAX_ALLOC_MB AND FACADELAB_SANITIZE MATCHES "address")
    # Under ASan any single allocation above the limit is a report (decompression bombs).
    set_tests_properties(fuzz.${name}.replay PROPERTIES
      ENVIRONMENT "ASAN_OPTIONS=max_allocation_size_mb=${ARG_MAX_ALLOC_MB}")
  endif()
  if(FACADELAB_FUZZ)
    add_executable(fuzz_${name} ${_src})
    target_link_libraries(fuzz_${name} PRIVATE ${ARG_LIBS})
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
    facadelab_warnings(fuzz_${name})
  endif()
  set_property(DIRECTORY PROPERTY facadelab_fuzz_names ${name} APPEND)
endfunction()

facadelab_fuzz_target(project LIBS facadelab::io)
facadelab_fuzz_target(geojson LIBS facadelab::io)
facadelab_fuzz_target(gpx LIBS facadelab::io)
facadelab_fuzz_target(image MAX_ALLOC_MB 256 LIBS facadelab::io opencv_core)
facadelab_fuzz_target(sequence LIBS facadelab::io)
facadelab_fuzz_target(gpscsv LIBS facadelab::io)
facadelab_fuzz_target(lattice LIBS facadelab::lattice facadelab::io)
facadelab_fuzz_target(grammar LIBS facadelab::grammar facadelab::io)
if(TARGET facadelab_aerial)
  facadelab_fuzz_target(worldfile LIBS facadelab::aerial)
  facadelab_fuzz_target(geotiff MAX_ALLOC_MB 256 LIBS facadelab::aerial opencv_core)
endif()

# Seed generator (scripts/fuzz.sh): images in every supported format and depth from the synth
# facade generator, GeoJSON/GPX/project files through our own writers.
if(FACADELAB_FUZZ)
  add_executable(fuzz_make_seeds ${_fuzz_dir}/make_seeds.cpp)
  target_link_libraries(fuzz_make_seeds PRIVATE facadelab::io facadelab::synth facadelab::lattice
                                                facadelab::grammar opencv_imgcodecs opencv_imgproc
                                                GDAL::GDAL)
  facadelab_warnings(fuzz_make_seeds)
  add_custom_target(facadelab_fuzz)
  get_property(_names DIRECTORY PROPERTY facadelab_fuzz_names)
  foreach(_n IN LISTS _names)
    add_dependencies(facadelab_fuzz fuzz_${_n})
  endforeach()
  add_dependencies(facadelab_fuzz fuzz_make_seeds)
endif()
