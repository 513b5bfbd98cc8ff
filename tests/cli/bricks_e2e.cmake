# bricks (issue #4, thesis §5.2) on a synthetic brick facade: with --mask (the wall) the periods
# are the rendered brick module within 1 px; bad masks are clear errors that write nothing.
set(scene ${WORK}/bricks/scene)
set(out ${WORK}/bricks/out)
file(REMOVE_RECURSE ${WORK}/bricks)
file(MAKE_DIRECTORY ${WORK}/bricks)
execute_process(COMMAND ${CLI} -q synth facade --seed 3 --out ${scene} RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "synth facade failed (${rc}): ${err}")
endif()
file(READ ${scene}/truth.json truth)
string(JSON style GET "${truth}" wall_style)
if(NOT style STREQUAL "brick")
  message(FATAL_ERROR "seed 3 was expected to be a brick facade, got ${style}")
endif()
string(JSON pitch GET "${truth}" brick_module brick_pitch)
string(JSON course GET "${truth}" brick_module course_pitch)
string(JSON scale GET "${truth}" rectifying_homography 0)  # frontal: a scale + shift

execute_process(COMMAND ${CLI} -q bricks ${scene}/image.png --mask ${scene}/wall_mask.png --out ${out} --json
                RESULT_VARIABLE rc OUTPUT_VARIABLE report ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "bricks --mask failed (${rc}): ${err}")
endif()
foreach(f bricks.json overlay.png)
  if(NOT EXISTS ${out}/${f})
    message(FATAL_ERROR "bricks did not write ${f}")
  endif()
endforeach()
file(READ ${out}/bricks.json bricks)
string(JSON h GET "${bricks}" h)
string(JSON width GET "${bricks}" brick_width)
string(JSON masked GET "${bricks}" masked)
string(JSON rows LENGTH "${bricks}" rows)
string(JSON spans LENGTH "${bricks}" rows 10 spans)
if(NOT masked)
  message(FATAL_ERROR "bricks.json says the spectra were not measured on the mask")
endif()
# |h - course / scale| < 1 and |width - pitch / scale| < 1, in milli-pixels (cmake math is integer).
foreach(pair "h;${h};${course}" "width;${width};${pitch}")
  list(GET pair 0 name)
  list(GET pair 1 got)
  list(GET pair 2 truthTexture)
  # Decimal strings to integer milli-units (3 decimals kept).
  string(REGEX MATCH "^[0-9]+(\\.[0-9]+)?" got "${got}")
  string(REGEX MATCH "^[0-9]+(\\.[0-9]+)?" truthTexture "${truthTexture}")
  string(REGEX MATCH "^[0-9]+(\\.[0-9]+)?" s "${scale}")
  foreach(v got truthTexture s)
    string(FIND "${${v}}" "." dot)
    if(dot EQUAL -1)
      set(${v} "${${v}}.000")
    else()
      string(APPEND ${v} "000")
    endif()
    string(REGEX REPLACE "^([0-9]+)\\.([0-9][0-9][0-9]).*" "\\1\\2" ${v} "${${v}}")
  endforeach()
  math(EXPR expected "${truthTexture} * 1000 / ${s}")  # milli-pixels in the image
  math(EXPR diff "${got} - ${expected}")
  if(diff LESS -1000 OR diff GREATER 1000)
    message(FATAL_ERROR "bricks ${name} ${got} mpx, truth ${expected} mpx: off by more than 1 px")
  endif()
  message(STATUS "bricks ${name}: ${got} mpx (truth ${expected} mpx)")
endforeach()
if(spans LESS 2)
  message(FATAL_ERROR "row 10 (a window floor) should be split into several wall spans, got ${spans}")
endif()
message(STATUS "bricks: ${rows} rows, row 10 has ${spans} spans")

# A mask of another size: exit 1 naming the mask, nothing written.
execute_process(COMMAND ${CLI} -q synth facade --seed 3 --width 400 --height 300 --out ${WORK}/bricks/small
                RESULT_VARIABLE rc)
execute_process(COMMAND ${CLI} -q bricks ${scene}/image.png --mask ${WORK}/bricks/small/wall_mask.png
                        --out ${WORK}/bricks/bad
                RESULT_VARIABLE rc ERROR_VARIABLE err)
string(FIND "${err}" "small/wall_mask.png" p)
if(NOT rc EQUAL 1 OR p EQUAL -1 OR EXISTS ${WORK}/bricks/bad)
  message(FATAL_ERROR "a mask of the wrong size should exit 1 naming it and write nothing, got ${rc}: ${err}")
endif()
# A mask with too little wall: exit 1, "too little wall", nothing written.
file(COPY ${scene}/occluder_mask.png DESTINATION ${WORK}/bricks/empty_mask)  # no occluders: all black
execute_process(COMMAND ${CLI} -q bricks ${scene}/image.png --mask ${WORK}/bricks/empty_mask/occluder_mask.png
                        --out ${WORK}/bricks/bad
                RESULT_VARIABLE rc ERROR_VARIABLE err)
string(FIND "${err}" "too little wall" p)
if(NOT rc EQUAL 1 OR p EQUAL -1 OR EXISTS ${WORK}/bricks/bad)
  message(FATAL_ERROR "an empty mask should exit 1 with 'too little wall' and write nothing, got ${rc}: ${err}")
endif()
