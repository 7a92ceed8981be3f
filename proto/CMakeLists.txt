# sed_proto: C++ code generated from sed.proto, plus the Python module (build/python/sedmon/sed_pb2.py).
protobuf_generate_cpp(SED_PROTO_SRCS SED_PROTO_HDRS sed.proto)
add_library(sed_proto STATIC ${SED_PROTO_SRCS} ${SED_PROTO_HDRS})
# Installed with the client (infer/CMakeLists.txt): proto/sed.pb.h under <prefix>/include/sedmon.
include(GNUInstallDirs)
target_include_directories(sed_proto PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/..>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/sedmon>)
target_link_libraries(sed_proto PUBLIC protobuf::libprotobuf)
set_target_properties(sed_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)
# Generated code is not ours to fix.
target_compile_options(sed_proto PRIVATE -w)

# The Python module goes inside the sedmon package (build/python/sedmon/sed_pb2.py), beside the
# package's sources that infer/CMakeLists.txt copies there: PYTHONPATH=build/python imports the
# package exactly as installed. There is no top-level sed_pb2.
set(SED_PYTHON_DIR ${CMAKE_BINARY_DIR}/python CACHE INTERNAL "the sedmon Python package's parent")
file(REMOVE ${SED_PYTHON_DIR}/sed_pb2.py)  # left by builds from before the package: none may use it
add_custom_command(
  OUTPUT ${SED_PYTHON_DIR}/sedmon/sed_pb2.py
  COMMAND ${CMAKE_COMMAND} -E make_directory ${SED_PYTHON_DIR}/sedmon
  COMMAND protobuf::protoc --python_out=${SED_PYTHON_DIR}/sedmon -I ${CMAKE_CURRENT_SOURCE_DIR}
          ${CMAKE_CURRENT_SOURCE_DIR}/sed.proto
  DEPENDS sed.proto
  COMMENT "Generating Python bindings from sed.proto (sedmon/sed_pb2.py)")
add_custom_target(sed_proto_python ALL DEPENDS ${SED_PYTHON_DIR}/sedmon/sed_pb2.py)
