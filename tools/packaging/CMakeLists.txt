# The Debian package sedmon_<version>_<arch>.deb: `cmake --build build --target package` (or
# `cd build && cpack -G DEB`). It holds every install() component of the build (client, daemon,
# python, train, tools, and any added later) and what only a system install has: the systemd unit,
# /etc/sedmon/sed-daemon.conf, /var/lib/sedmon/model/, /usr/share/doc/sedmon/{copyright,changelog.gz}
# and the maintainer scripts. Depends: dpkg-shlibdeps, and the unlinked runtime( lines of
# third_party/packages.txt. tests/python/package_test.py builds it,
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

# Depends: what dpkg-shlibdeps finds the packaged binaries need (CPACK_DEBIAN_PACKAGE_SHLIBDEPS
# below: each library's package at the oldest version with the symbols they use, from its shlibs or
# symbols file), plus the runtime( packages of third_party/packages.txt that no binary links
# (loaded, scripts, unit, python), which no tool can derive, each at least at its version there
# (Debian 12's, what the scripts and the Python client were tested with).
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${SED_SOURCE_ROOT}/third_party/packages.txt)
file(STRINGS ${SED_SOURCE_ROOT}/third_party/packages.txt SED_RUNTIME_LINES
     REGEX "^[a-z0-9][^ ]*[ ]+[^ ]+[ ]+runtime\\(")
set(SED_UNLINKED_DEPENDS "")
foreach(line IN LISTS SED_RUNTIME_LINES)
  string(REGEX REPLACE "^([^ ]+)[ ]+([^ ]+)[ ]+runtime\\(([^)]*)\\).*" "\\1;\\2;\\3" fields "${line}")
  list(GET fields 0 package)
  list(GET fields 1 version)
  list(GET fields 2 users)
  # A package that a binary links comes from dpkg-shlibdeps, at the version its symbols need.
  if(NOT users MATCHES "(^|,)(sed_daemon|train_sed|sed_replay|sed_stream|sed_bench)(,|$)")
    list(APPEND SED_UNLINKED_DEPENDS "${package} (>= ${version})")
  endif()
endforeach()
if(NOT SED_UNLINKED_DEPENDS)
  message(FATAL_ERROR "third_party/packages.txt declares no unlinked runtime( package (python, "
                      "scripts, unit, loaded): the .deb would miss them")
endif()
list(JOIN SED_UNLINKED_DEPENDS ", " SED_DEB_DEPENDS)

# The maintainer: a placeholder that is honestly not an address (.invalid never resolves); set it
# when publishing the package (docs/deployment.md, "Publishing the package").
set(SED_PACKAGE_MAINTAINER "sedmon developers <maintainer-not-set@sedmon.invalid>" CACHE STRING
    "Maintainer field of the .deb: set it to a real name and address before publishing")

# /usr/share/doc/sedmon: the machine-readable copyright file and, a native package's, changelog.gz
# (made here, gzip -n: the same bytes on every build).
set(SED_CHANGELOG ${CMAKE_CURRENT_BINARY_DIR}/changelog)
string(TIMESTAMP SED_CHANGELOG_DATE "%a, %d %b %Y 00:00:00 +0000" UTC)
file(WRITE ${SED_CHANGELOG}
     "sedmon (${SED_VERSION}) unstable; urgency=medium\n\n"
     "  * Built from the sedmon source tree; its history is the git log.\n\n"
     " -- ${SED_PACKAGE_MAINTAINER}  ${SED_CHANGELOG_DATE}\n")
execute_process(COMMAND gzip -9 -n -f ${SED_CHANGELOG} RESULT_VARIABLE gzip_result)
if(NOT gzip_result EQUAL 0)
  message(FATAL_ERROR "gzip ${SED_CHANGELOG} failed (${gzip_result})")
endif()
install(FILES ${SED_PACKAGING_DIR}/copyright ${SED_CHANGELOG}.gz
        DESTINATION ${CMAKE_INSTALL_DATADIR}/doc/sedmon COMPONENT system EXCLUDE_FROM_ALL)

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME sedmon)
set(CPACK_PACKAGE_VERSION ${SED_VERSION})
set(CPACK_PACKAGE_CONTACT "${SED_PACKAGE_MAINTAINER}")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "detects signs of engagement decrease in human-robot interaction")
# The long description: CPack puts one space before each line (Debian policy 5.6.13), so none here;
# lines under 80 columns.
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION
    "sed_daemon serves an exported model to robots over TCP or TLS, as a systemd
service; train_sed trains and exports one from a corpus of OpenFace, openSMILE
and ELAN files. With sed_replay, sed_stream, sed_bench, the C++ client library
with its CMake package, and the Python client (import sedmon).")
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "${SED_DEB_DEPENDS}")
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)  # dpkg-shlibdeps (dpkg-dev) adds the linked libraries' packages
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
# cpack from any copy of the build folder (relocate.cmake): the folder to install from is the one
# cpack reads CPackConfig.cmake from, evaluated then (CPack writes these values unescaped, as
# CPACK_VERBATIM_VARIABLES is off), not this configure's absolute path.
set(CPACK_SED_CONFIGURED_BINARY_DIR ${CMAKE_BINARY_DIR})
set(CPACK_SED_BINARY_DIR "\${CMAKE_CURRENT_LIST_DIR}")
set(CPACK_INSTALL_CMAKE_PROJECTS "\${CMAKE_CURRENT_LIST_DIR};${PROJECT_NAME};ALL;/")
set(CPACK_PROJECT_CONFIG_FILE ${SED_PACKAGING_DIR}/relocate.cmake)
include(CPack)
