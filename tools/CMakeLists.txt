# Tools that are not part of the product's two binaries: replayer, benchmarks (added by later issues).
file(GLOB SED_TOOL_MAINS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_main.cc)
foreach(main ${SED_TOOL_MAINS})
  get_filename_component(name ${main} NAME_WE)
  string(REGEX REPLACE "_main$" "" name ${name})
  add_executable(${name} ${main})
  target_link_libraries(${name} PRIVATE sed_train sed_client CLI11::CLI11)
endforeach()
