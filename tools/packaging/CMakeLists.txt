# The Debian package sedmon_<version>_<arch>.deb: `cmake --build build --target package` (or
# `cd build && cpack -G DEB`). It holds every install() component of the build (client, daemon,
# python, train, tools, and any added later) and what only a system install has: the systemd unit,
# /etc/sedmon/sed-daemon.conf, /var/lib/sedmon/model/ and the maintainer scripts. Depends is read
# from the runtime lines of third_party/packages.txt. tests/python/package_test.py builds it,
# checks its files against sedmon.files and its Depends against what the binaries link, and runs
# the daemon out of it. Added last by the top-level CMakeLists.txt: CPack lists the components
# declared before it.
include(GNUInstallDirs)
set(SED_PACKAGING_DIR ${CMAKE_CURRENT_SOURCE_DIR})

# Component `system`: left out of a plain `cmake --install` (whose --prefix cannot move /etc and
# /var), installed by CPack below.
install(FILES ${SED_PACKAGING_DIR}/sed-daemon.service DESTINATION lib/systemd/system
        COMPONENT system EXCLUDE_FROM_ALL)
install(FILES ${SED_PACKAGING_DIR}/sed-daemon.conf DESTINATION /etc/sedmon
        COMPONENT system EXCLUDE_FROM_ALL)
# Where the shipped config's `model` points; the administrator puts the model there.
install(DIRECTORY DESTINATION /var/lib/sedmon/model COMPONENT system EXCLUDE_FROM_ALL)
install(FILES ${SED_SOURCE_ROOT}/docs/deployment.md ${SED_SOURCE_ROOT}/docs/daemon.md
              ${SED_SOURCE_ROOT}/docs/security.md
        DESTINATION ${CMAKE_INSTALL_DATADIR}/doc/sedmon COMPONENT daemon)

# Depends: the packages of third_party/packages.txt whose why starts with "runtime(", each at
# least at the version listed (the build packages, -dev, are not needed to run).
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${SED_SOURCE_ROOT}/third_party/packages.txt)
file(STRINGS ${SED_SOURCE_ROOT}/third_party/packages.txt SED_RUNTIME_LINES
     REGEX "^[a-z0-9][^ ]*[ ]+[^ ]+[ ]+runtime\\(")
set(SED_RUNTIME_DEPENDS "")
foreach(line IN LISTS SED_RUNTIME_LINES)
  string(REGEX REPLACE "^([^ ]+)[ ]+([^ ]+).*" "\\1 (>= \\2)" depend "${line}")
  list(APPEND SED_RUNTIME_DEPENDS "${depend}")
endforeach()
if(NOT SED_RUNTIME_DEPENDS)
  message(FATAL_ERROR "third_party/packages.txt declares no runtime( package: the .deb would "
                      "have no Depends")
endif()
list(JOIN SED_RUNTIME_DEPENDS ", " SED_DEB_DEPENDS)

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME sedmon)
set(CPACK_PACKAGE_VERSION ${SED_VERSION})
set(CPACK_PACKAGE_CONTACT "sedmon maintainers <sedmon@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "detection of signs of engagement decrease in human-robot interaction")
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION
    "sed_daemon serves an exported model to robots over TCP or TLS (a systemd service), and
 train_sed trains and exports one from a corpus of OpenFace, openSMILE and ELAN files.
 With sed_replay, sed_stream, sed_bench, the C++ client library with its CMake package,
 and the Python client (import sedmon).")
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "${SED_DEB_DEPENDS}")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)  # sedmon_<version>_<arch>.deb
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
# Every component in one package: those of install() above and of the other folders.
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_COMPONENTS_GROUPING ALL_COMPONENTS_IN_ONE)
# Unstripped, train_sed and sed_daemon make the package several times larger and slower to build.
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${SED_PACKAGING_DIR}/conffiles ${SED_PACKAGING_DIR}/postinst ${SED_PACKAGING_DIR}/prerm
    ${SED_PACKAGING_DIR}/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
