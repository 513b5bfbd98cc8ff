# `cmake --install` of the build into a scratch prefix installs what the .deb carries
# (cpack -G DEB packages the same install rules): both binaries, the .desktop entry, the icon,
# the MIME XML of every application/* type the .desktop entry names, and the sample project.
# The .desktop entry must not claim inode/directory (that makes the editor a handler of every
# folder in the file manager).
file(REMOVE_RECURSE ${STAGE})
execute_process(COMMAND ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${STAGE}
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cmake --install failed (${rc}): ${err}")
endif()
set(_want bin/facadelab-cli share/facadelab/samples/sample.facadelab
    share/facadelab/samples/sequence/frames share/doc/facadelab/README.md
    share/doc/facadelab/method.md)
if(UI)
  list(APPEND _want bin/facadelab share/applications/facadelab.desktop
       share/icons/hicolor/scalable/apps/facadelab.svg share/mime/packages/facadelab.xml)
endif()
foreach(f IN LISTS _want)
  if(NOT EXISTS ${STAGE}/${f})
    message(FATAL_ERROR "not installed: ${f}")
  endif()
endforeach()
if(UI)
  file(READ ${STAGE}/share/applications/facadelab.desktop desktop)
  string(FIND "${desktop}" "inode/directory" pos)
  if(NOT pos EQUAL -1)
    message(FATAL_ERROR "facadelab.desktop claims inode/directory")
  endif()
  string(REGEX MATCH "MimeType=([^\n]*)" _ "${desktop}")
  string(REPLACE ";" " " types "${CMAKE_MATCH_1}")
  separate_arguments(types)
  file(GLOB _xml ${STAGE}/share/mime/packages/*.xml)
  set(mime "")
  foreach(x IN LISTS _xml)
    file(READ ${x} t)
    string(APPEND mime "${t}")
  endforeach()
  foreach(t IN LISTS types)
    if(t MATCHES "^application/")  # image/* are the system's types
      string(FIND "${mime}" "type=\"${t}\"" pos)
      if(pos EQUAL -1)
        message(FATAL_ERROR "facadelab.desktop names ${t}, but no installed MIME XML defines it")
      endif()
    endif()
  endforeach()
endif()
