# One GoogleTest executable per engine module; sources are the folder's *.cpp.
foreach(module core io synth mosaic aerial lattice inpaint model grammar semantics pipeline)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
