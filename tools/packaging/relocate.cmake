# CPACK_PROJECT_CONFIG_FILE of the .deb: lets `cpack` run from a copy of the build folder. CMake's
# install scripts (every cmake_install.cmake) name the build folder by its absolute path, so a copy
# would package the original's files, or fail once the original is gone. cpack reads this file
# before it installs anything; when the folder it read CPackConfig.cmake from is not the folder
# the build was configured in, the copy's install scripts are rewritten to name the copy (each
# file replaced by rename, so that a hard-linked copy leaves the original as it was). The source
# tree is still read where it was configured (docs, headers, maintainer scripts).
# REQUIRES: CPACK_SED_BINARY_DIR, the folder of the CPackConfig.cmake being read, and
# CPACK_SED_CONFIGURED_BINARY_DIR (tools/packaging/CMakeLists.txt sets both).
if(NOT CPACK_SED_BINARY_DIR OR NOT CPACK_SED_CONFIGURED_BINARY_DIR)
  message(FATAL_ERROR "relocate.cmake: CPACK_SED_BINARY_DIR or CPACK_SED_CONFIGURED_BINARY_DIR unset")
endif()
get_filename_component(sed_copy "${CPACK_SED_BINARY_DIR}" REALPATH)
get_filename_component(sed_original "${CPACK_SED_CONFIGURED_BINARY_DIR}" REALPATH)
set(sed_stamp "${sed_copy}/.sed_relocated_from")
set(sed_done "")
if(EXISTS "${sed_stamp}")
  file(READ "${sed_stamp}" sed_done)
endif()
if(NOT sed_copy STREQUAL sed_original AND NOT sed_done STREQUAL sed_original)
  message(STATUS "CPack: a copy of the build folder ${sed_original}: its install scripts now name ${sed_copy}")
  file(GLOB_RECURSE sed_scripts LIST_DIRECTORIES false "${sed_copy}/*cmake_install.cmake")
  foreach(script IN LISTS sed_scripts)
    get_filename_component(name "${script}" NAME)
    if(name STREQUAL "cmake_install.cmake")
      file(READ "${script}" text)
      string(REPLACE "${sed_original}/" "${sed_copy}/" text "${text}")
      string(REPLACE "${sed_original}\"" "${sed_copy}\"" text "${text}")
      file(WRITE "${script}.relocated" "${text}")
      file(RENAME "${script}.relocated" "${script}")
    endif()
  endforeach()
  file(WRITE "${sed_stamp}" "${sed_original}")
endif()
