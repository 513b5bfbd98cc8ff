# facadelab_warnings(target): the project's warning set; -Werror when FACADELAB_WERROR (CI).
function(facadelab_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic
    -Wnon-virtual-dtor -Wcast-align -Wunused -Woverloaded-virtual
    # OpenCV 4.6 headers mix enum types in arithmetic.
    -Wno-deprecated-enum-enum-conversion)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # -Wshadow=local is gcc's spelling; -Wno-restrict: GCC 12 false positives on std::string
    # concatenation at -O2/-O3 (GCC PR 105329).
    target_compile_options(${target} PRIVATE -Wshadow=local -Wno-restrict)
  elseif(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    target_compile_options(${target} PRIVATE -Wshadow-uncaptured-local)
  endif()
  if(FACADELAB_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# facadelab_engine_library(name [SOURCES ...] PUBLIC_LIBS ... PRIVATE_LIBS ...)
# One library per engine folder: facadelab_<name>, alias facadelab::<name>. Without SOURCES,
# the folder's *.cpp files are the sources.
function(facadelab_engine_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_LIBS;PRIVATE_LIBS" ${ARGN})
  if(NOT ARG_SOURCES)
    file(GLOB ARG_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
  endif()
  if(NOT ARG_SOURCES)
    # Header-only so far (a folder whose implementation has not landed yet).
    add_library(facadelab_${name} INTERFACE)
    add_library(facadelab::${name} ALIAS facadelab_${name})
    target_include_directories(facadelab_${name} INTERFACE ${PROJECT_SOURCE_DIR})
    target_link_libraries(facadelab_${name} INTERFACE ${ARG_PUBLIC_LIBS})
    return()
  endif()
  add_library(facadelab_${name} STATIC ${ARG_SOURCES})
  add_library(facadelab::${name} ALIAS facadelab_${name})
  target_include_directories(facadelab_${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(facadelab_${name} PUBLIC ${ARG_PUBLIC_LIBS} PRIVATE ${ARG_PRIVATE_LIBS})
  set_target_properties(facadelab_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  facadelab_warnings(facadelab_${name})
endfunction()

# facadelab_gtest(name [SOURCES ...] LIBS ...): one GoogleTest executable registered with ctest
# (tests discovered individually). Without SOURCES, the folder's *.cpp files are used.
function(facadelab_gtest name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  if(NOT ARG_SOURCES)
    file(GLOB ARG_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    FACADELAB_SOURCE_DIR="${PROJECT_SOURCE_DIR}" FACADELAB_BINARY_DIR="${PROJECT_BINARY_DIR}")
  facadelab_warnings(${name})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
    PROPERTIES TIMEOUT ${ARG_TIMEOUT} LABELS "${ARG_LABELS}")
endfunction()
