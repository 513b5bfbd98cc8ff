# One Eigen configuration for every facadelab translation unit, and no foreign-compiled Eigen
# code in our links (an ASan report in fitPpca). Included by the top-level CMakeLists after find_package(Ceres),
# before any target: link_libraries() below applies to every engine/ui/app/test/fuzz target.
#
# Why (the ASan heap-buffer-overflow in semantics fitPpca, found 2026-12-17):
#   Eigen's heap functions (Eigen::internal::aligned_malloc / aligned_free, Memory.h) are inline
#   and come in two incompatible variants chosen by macros at compile time: plain malloc/free
#   when EIGEN_MALLOC_ALREADY_ALIGNED (glibc x86-64, 16-byte SIMD, *and not* __SANITIZE_ADDRESS__),
#   else the "handmade" variant, which over-allocates and stores the original pointer in the 8
#   bytes before the block it returns; its free reads those 8 bytes.
#   Debian's Ceres::ceres CMake target is the STATIC archive libceres.a, built without ASan: its
#   members carry ~335 weak (COMDAT) Eigen definitions, among them an out-of-line
#   aligned_malloc that is plain malloc. The linker keeps the first weak definition it sees, and
#   libceres.a comes before libfacadelab_semantics.a on facadelab-cli's link line, so under ASan
#   scrub.cpp's out-of-line calls to aligned_malloc went to Ceres' plain-malloc copy while its
#   inlined aligned_free was the handmade one (ASan defines __SANITIZE_ADDRESS__ in our TUs):
#   the free read 8 bytes before a malloc block = heap-buffer-overflow (cli.facade_e2e,
#   cli.semantics_segment_complete_scrub). semantics_test passed because it does not link Ceres.
#   `nm -C` shows it: scrub.cpp.o's W aligned_malloc is handmade (malloc(size+16), store at -8),
#   libceres.a(covariance_impl.cc.o)'s W aligned_malloc is a bare call to malloc.
#   The release build links the same foreign copies; it works only because Debian's Ceres and
#   our release TUs happen to pick the same variant today. Any flag that changes Eigen's choice
#   in our TUs (-march=native/-mavx: 32-byte alignment -> handmade) would corrupt the heap there.
#
# The fix, two parts:
#   1. Ceres is linked as the shared libceres.so (same Debian package, same version). Its
#      Eigen instantiations are hidden inside it (it exports no Eigen::internal symbol; checked
#      with nm -D), and no Eigen object crosses the Ceres API we use (raw double arrays), so
#      our links contain only Eigen code compiled with our flags. Target: facadelab::ceres.
#   2. Every TU we compile gets the same Eigen definitions (facadelab_eigen, linked everywhere):
#        EIGEN_MALLOC_ALREADY_ALIGNED=0   always the handmade heap functions, so allocation and
#                                         free agree whatever a TU's sanitizer or -m flags are
#                                         (costs <= 16 bytes per heap block)
#        EIGEN_MAX_ALIGN_BYTES=16         one layout for fixed-size Eigen members in every TU
#                                         (caps the static alignment; heap blocks stay aligned
#                                         to whatever a TU's SIMD needs, the handmade free does
#                                         not depend on it)
#   With a static-only Ceres (not Debian), part 2 would make the foreign plain-malloc copy
#   mismatch even in release, so then neither part applies and sanitizer builds are refused.

set(_facadelab_ceres_shared "")
get_target_property(_facadelab_ceres_type Ceres::ceres TYPE)
if(_facadelab_ceres_type STREQUAL "SHARED_LIBRARY")
  set(_facadelab_ceres_shared Ceres::ceres)
else()
  get_target_property(_facadelab_ceres_loc Ceres::ceres IMPORTED_LOCATION_RELEASE)
  if(NOT _facadelab_ceres_loc)
    get_target_property(_facadelab_ceres_loc Ceres::ceres LOCATION)
  endif()
  get_filename_component(_facadelab_ceres_dir "${_facadelab_ceres_loc}" DIRECTORY)
  find_library(FACADELAB_CERES_SHARED_LIBRARY NAMES libceres.so
               HINTS "${_facadelab_ceres_dir}" NO_DEFAULT_PATH)
  if(FACADELAB_CERES_SHARED_LIBRARY)
    add_library(facadelab_ceres_shared SHARED IMPORTED)
    get_target_property(_facadelab_ceres_inc Ceres::ceres INTERFACE_INCLUDE_DIRECTORIES)
    # The headers need glog (CHECK macros), Eigen and threads; the solver's own dependencies
    # (SuiteSparse, BLAS, ...) are libceres.so's NEEDED entries.
    set_target_properties(facadelab_ceres_shared PROPERTIES
      IMPORTED_LOCATION "${FACADELAB_CERES_SHARED_LIBRARY}"
      INTERFACE_INCLUDE_DIRECTORIES "${_facadelab_ceres_inc}"
      INTERFACE_LINK_LIBRARIES "glog::glog;Eigen3::Eigen;Threads::Threads")
    set(_facadelab_ceres_shared facadelab_ceres_shared)
  endif()
endif()

add_library(facadelab_eigen INTERFACE)
target_link_libraries(facadelab_eigen INTERFACE Eigen3::Eigen)
add_library(facadelab_ceres INTERFACE)
add_library(facadelab::ceres ALIAS facadelab_ceres)
if(_facadelab_ceres_shared)
  target_link_libraries(facadelab_ceres INTERFACE ${_facadelab_ceres_shared})
  target_compile_definitions(facadelab_eigen INTERFACE
    EIGEN_MALLOC_ALREADY_ALIGNED=0 EIGEN_MAX_ALIGN_BYTES=16)
else()
  if(FACADELAB_SANITIZE)
    message(FATAL_ERROR "facadelab: only a static Ceres (${_facadelab_ceres_loc}) was found; "
      "its non-instrumented Eigen code would be mixed into the sanitizer build "
      "(see cmake/FacadelabEigen.cmake). Install a shared libceres.so.")
  endif()
  message(WARNING "facadelab: linking the static Ceres ${_facadelab_ceres_loc}; its Eigen "
    "code must match our compile flags (cmake/FacadelabEigen.cmake)")
  target_link_libraries(facadelab_ceres INTERFACE Ceres::ceres)
endif()
link_libraries(facadelab_eigen)
