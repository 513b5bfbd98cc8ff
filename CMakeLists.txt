cmake_minimum_required(VERSION 3.25)
# C is enabled because VTK's MPI target needs it (STYLE.md, Debian VTK 9.1).
project(facadelab VERSION 0.1.0 LANGUAGES C CXX)

include(GNUInstallDirs)

# The version, written only in project() above: a generated header for the binaries' --version
# and the editor's About box, and CPack's package version (cmake/FacadelabPackaging.cmake).
configure_file(cmake/facadelab_version.h.in ${PROJECT_BINARY_DIR}/generated/facadelab_version.h @ONLY)
add_library(facadelab_version INTERFACE)
add_library(facadelab::version ALIAS facadelab_version)
target_include_directories(facadelab_version INTERFACE ${PROJECT_BINARY_DIR}/generated)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(FACADELAB_WERROR "Treat warnings as errors (on in CI)" OFF)
option(FACADELAB_BUILD_UI "Build the Qt6 editor" ON)
option(FACADELAB_BUILD_TESTS "Build the tests" ON)
option(FACADELAB_FUZZ "Build the libFuzzer targets in tests/fuzz (clang only)" OFF)
set(FACADELAB_SANITIZE "" CACHE STRING "comma list: address,undefined")

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

include(cmake/FacadelabWarnings.cmake)
# Before any target: sanitizer flags apply to everything (cmake/Sanitizers.cmake).
include(cmake/Sanitizers.cmake)

find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs videoio features2d calib3d flann ml dnn)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(tinyxml2 REQUIRED)
find_package(CLI11 REQUIRED)
# GeoTIFF maps, their CRS and WGS84 -> map CRS (OGR/PROJ); linked PRIVATE into engine/aerial.
find_package(GDAL 3 REQUIRED)
find_package(Threads REQUIRED)
# Eigen's configuration, the same in every target, and Ceres linked shared so no Eigen code
# compiled with other flags enters our links (cmake/FacadelabEigen.cmake: the fitPpca ASan report).
include(cmake/FacadelabEigen.cmake)

if(FACADELAB_BUILD_UI)
  find_package(Qt6 6.2 REQUIRED COMPONENTS Core Gui Widgets Concurrent Svg Test)
  # VTK for the 3D building view (ui/views only, linked PRIVATE there). Explicit components
  # only: Debian's VTK 9.1 GUISupportQt module is built against Qt5 and must never be linked
  # into this Qt6 process (STYLE.md).
  find_package(VTK 9.1 REQUIRED COMPONENTS
    CommonCore CommonDataModel CommonExecutionModel FiltersCore FiltersSources
    RenderingCore RenderingOpenGL2 InteractionStyle IOImport IOExport IOGeometry IOImage)
endif()

add_subdirectory(engine)
if(FACADELAB_BUILD_UI)
  add_subdirectory(render)  # the Qt-free VTK scene (editor and CLI)
  add_subdirectory(ui)
endif()
add_subdirectory(app)

# Install rules are in app/CMakeLists.txt; `cpack -G DEB` in the build folder makes the .deb.
include(cmake/FacadelabPackaging.cmake)

if(FACADELAB_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  # Fuzz targets (FACADELAB_FUZZ, clang) and, in every build, their regression replays.
  add_subdirectory(tests/fuzz)
endif()
