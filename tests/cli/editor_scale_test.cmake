# The editor under QT_SCALE_FACTOR=0.75 (offscreen): it warns and runs at scale 1. (Live on X
# at 0.75 the window was 960 x 600 on screen with bands left unpainted; the widgets' own
# painting, which --screenshot grabs, looked right either way, so the warning is what fails
# here without the guard.)
set(ENV{QT_QPA_PLATFORM} offscreen)
set(ENV{QT_SCALE_FACTOR} 0.75)
set(png ${OUT}/scale.png)
execute_process(COMMAND ${EXE} --screenshot ${png} --size 1280x800 RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "facadelab --screenshot failed (${rc}): ${err}")
endif()
if(NOT err MATCHES "QT_SCALE_FACTOR=0.75 is below 1")
  message(FATAL_ERROR "no warning about the scale factor: ${err}")
endif()
# PNG IHDR: width and height, big-endian, at bytes 16..23.
file(READ ${png} hdr OFFSET 16 LIMIT 8 HEX)
string(SUBSTRING "${hdr}" 0 8 w)
string(SUBSTRING "${hdr}" 8 8 h)
math(EXPR w "0x${w}")
math(EXPR h "0x${h}")
if(NOT w EQUAL 1280 OR NOT h EQUAL 800)
  message(FATAL_ERROR "the window was drawn ${w} x ${h}, not 1280 x 800")
endif()
message(STATUS "QT_SCALE_FACTOR=0.75: warned, drawn ${w} x ${h}")
