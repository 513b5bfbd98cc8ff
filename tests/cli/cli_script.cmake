# Helpers of the facadelab-cli end-to-end scripts (run with `cmake -P`, ${CLI} = the binary):
# one way to run the CLI and check its exit code, what it says on stderr, and the files it
# wrote, so every script fails with the same kind of message.

# cli_run(EXPECT_RC WHAT ARGS...): runs ${CLI} ARGS...; another exit code fails the script with
# WHAT and the CLI's stderr. Afterwards cli_out / cli_err hold its stdout / stderr.
function(cli_run expect_rc what)
  execute_process(COMMAND ${CLI} ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL ${expect_rc})
    message(FATAL_ERROR "${what}: exit ${rc} (expected ${expect_rc}): ${err}")
  endif()
  set(cli_out "${out}" PARENT_SCOPE)
  set(cli_err "${err}" PARENT_SCOPE)
endfunction()

# cli_refuses(EXPECT_RC NEEDLE OUT WHAT ARGS...): bad input is refused: exit EXPECT_RC, NEEDLE
# (may be "") on stderr, and no OUT directory (nothing half-written is left behind); cli_out /
# cli_err as with cli_run.
function(cli_refuses expect_rc needle outdir what)
  cli_run(${expect_rc} "${what}" ${ARGN})
  string(FIND "${cli_err}" "${needle}" p)
  if(p EQUAL -1 OR EXISTS ${outdir})
    message(FATAL_ERROR "${what}: stderr should say '${needle}' and ${outdir} must not exist: ${cli_err}")
  endif()
  set(cli_out "${cli_out}" PARENT_SCOPE)
  set(cli_err "${cli_err}" PARENT_SCOPE)
endfunction()

# cli_expect_files(DIR FILES...): a command wrote every file of FILES in DIR, none of them
# (nearly) empty.
function(cli_expect_files dir)
  foreach(f ${ARGN})
    if(NOT EXISTS ${dir}/${f})
      message(FATAL_ERROR "${dir}/${f} was not written")
    endif()
    file(SIZE ${dir}/${f} size)
    if(size LESS 100)
      message(FATAL_ERROR "${f} is suspiciously small (${size} bytes)")
    endif()
  endforeach()
endfunction()

# frames_with_corrupt_one(DIR NAME): DIR (made afresh) holds a copy of ${WORK}/seq/frames with
# the frame NAME replaced by a text file.
function(frames_with_corrupt_one dir name)
  file(REMOVE_RECURSE ${dir})
  file(MAKE_DIRECTORY ${dir})
  file(GLOB frames ${WORK}/seq/frames/*.png)
  file(COPY ${frames} DESTINATION ${dir})
  file(WRITE ${dir}/${name} "this is not a PNG file")
endfunction()
