# The Python client, the package `sedmon` (infer/python/sedmon/): its sources are copied at build
# time beside the generated sedmon/sed_pb2.py (proto/CMakeLists.txt), so that PYTHONPATH=build/python
# imports it as installed. Component `python`, in Debian's path for /usr/bin/python3.
file(GLOB SED_PYTHON_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/sedmon/*.py
     ${CMAKE_CURRENT_SOURCE_DIR}/sedmon/py.typed)
set(SED_PYTHON_COPIES)
foreach(src ${SED_PYTHON_SRCS})
  get_filename_component(name ${src} NAME)
  add_custom_command(OUTPUT ${SED_PYTHON_DIR}/sedmon/${name}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${src} ${SED_PYTHON_DIR}/sedmon/${name}
    DEPENDS ${src})
  list(APPEND SED_PYTHON_COPIES ${SED_PYTHON_DIR}/sedmon/${name})
endforeach()
add_custom_target(sed_python ALL DEPENDS ${SED_PYTHON_COPIES})
add_dependencies(sed_python sed_proto_python)
install(DIRECTORY ${SED_PYTHON_DIR}/sedmon DESTINATION lib/python3/dist-packages COMPONENT python
        PATTERN __pycache__ EXCLUDE)
