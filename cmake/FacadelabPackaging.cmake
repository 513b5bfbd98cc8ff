# CPack: `cpack -G DEB` in a configured and built build folder makes facadelab_<version>_<arch>.deb
# with what app/CMakeLists.txt installs (the binaries, the .desktop entry, the icon, the MIME type
# of .facadelab projects and the sample project). The package dependencies are computed from the
# binaries' shared libraries by dpkg-shlibdeps, so they name exactly the Debian 12 libraries the
# build linked (Qt6, VTK 9.1, OpenCV, Ceres, GDAL...), not a hand-kept list that drifts.
set(CPACK_PACKAGE_NAME facadelab)
set(CPACK_PACKAGE_VENDOR "facadelab")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "Editor and command line for clean facade texture maps from images")
set(CPACK_PACKAGE_DESCRIPTION
    "facadelab turns image sequences, single facade photos and aerial maps into clean facade
 texture maps: capture planning over aerial maps, clean-up of image sequences by timeline
 inpainting, window-lattice discovery and facade semantics, with hand corrections and export.")
set(CPACK_PACKAGE_CONTACT "facadelab maintainers <facadelab@localhost>")
set(CPACK_RESOURCE_FILE_README ${PROJECT_SOURCE_DIR}/README.md)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_GENERATOR DEB)
set(CPACK_SOURCE_GENERATOR TGZ)
set(CPACK_SOURCE_IGNORE_FILES "/\\\\.git/;/build[^/]*/;/out/")

set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)  # facadelab_0.1.0_amd64.deb
set(CPACK_DEBIAN_PACKAGE_SECTION graphics)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# What dpkg-shlibdeps cannot see, because it is loaded as a plugin at run time: the xcb (and
# offscreen) platform plugins and the SVG icon engine (the editor's icons are SVG).
set(CPACK_DEBIAN_PACKAGE_DEPENDS "qt6-qpa-plugins, libqt6svg6")
# desktop-file-utils and shared-mime-info refresh their caches through dpkg triggers when the
# .desktop entry and the MIME XML land in /usr/share; they are recommended, not required (the
# CLI works without a desktop).
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "shared-mime-info, desktop-file-utils, xvfb")

include(CPack)
