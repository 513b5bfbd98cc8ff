# Include rules of the architecture (STYLE.md: data flows one way, io -> engine -> pipeline ->
# CLI | UI; the engine is Qt-free and VTK-free). One scan loop for every rule set, chosen with
# -DCHECK=...:
#   qt_vtk  engine/   no Qt or VTK header
#   layers  engine/   nothing of render/, ui/, app/
#           render/   (the Qt-free VTK scene) nothing of ui/, app/, and no Qt header
#           app/cli/  (the batch front end) nothing of ui/ (it may use render/)
# A rule is "folder|regex"; the regex is matched against each #include line.
set(inc "^[ \t]*#[ \t]*include[ \t]*")
if(CHECK STREQUAL "qt_vtk")
  set(rules "engine|${inc}[<\"](Q[A-Za-z]+|qt[a-z]*/|vtk[A-Za-z0-9_]+)")
  set(what "no Qt/VTK includes")
elseif(CHECK STREQUAL "layers")
  set(rules
    "engine|${inc}\"(ui/|render/|app/)"
    "render|${inc}(\"(ui/|app/)|<Q[A-Za-z]+)"
    "app/cli|${inc}\"ui/")
  set(what "no upward includes")
else()
  message(FATAL_ERROR "CHECK must be qt_vtk or layers, not '${CHECK}'")
endif()
set(bad "")
set(total 0)
foreach(rule IN LISTS rules)
  string(FIND "${rule}" "|" bar)
  string(SUBSTRING "${rule}" 0 ${bar} dir)
  math(EXPR from "${bar} + 1")
  string(SUBSTRING "${rule}" ${from} -1 regex)
  file(GLOB_RECURSE files "${SOURCE_DIR}/${dir}/*.h" "${SOURCE_DIR}/${dir}/*.hpp"
       "${SOURCE_DIR}/${dir}/*.cpp")
  list(LENGTH files n)
  math(EXPR total "${total} + ${n}")
  foreach(f IN LISTS files)
    file(STRINGS "${f}" lines REGEX "${regex}")
    if(lines)
      list(APPEND bad "${f}: ${lines}")
    endif()
  endforeach()
endforeach()
if(total LESS 20)
  message(FATAL_ERROR "found only ${total} sources under ${SOURCE_DIR} — wrong path?")
endif()
if(bad)
  string(REPLACE ";" "\n" bad "${bad}")
  message(FATAL_ERROR "include rule broken (${CHECK}):\n${bad}")
endif()
message(STATUS "checked ${total} files (${CHECK}): ${what}")
