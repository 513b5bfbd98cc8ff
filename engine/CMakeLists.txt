# The engine: Qt-free and VTK-free. One static library per folder.
add_subdirectory(core)
add_subdirectory(geometry)
add_subdirectory(io)
add_subdirectory(synth)
add_subdirectory(lattice)
add_subdirectory(mosaic)
add_subdirectory(aerial)
add_subdirectory(pipeline)
