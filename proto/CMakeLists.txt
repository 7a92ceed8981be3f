# sed_proto: C++ code generated from sed.proto into build/proto/include/sedmon/ (included as
# "sedmon/sed.pb.h", as installed with the client), plus the Python module
# (build/python/sedmon/sed_pb2.py).
set(SED_PROTO_OUT ${CMAKE_CURRENT_BINARY_DIR}/include/sedmon)
file(MAKE_DIRECTORY ${SED_PROTO_OUT})
add_custom_command(
  OUTPUT ${SED_PROTO_OUT}/sed.pb.h ${SED_PROTO_OUT}/sed.pb.cc
  COMMAND protobuf::protoc --cpp_out=${SED_PROTO_OUT} -I ${CMAKE_CURRENT_SOURCE_DIR}
          ${CMAKE_CURRENT_SOURCE_DIR}/sed.proto
  DEPENDS sed.proto protobuf::protoc
  COMMENT "Generating C++ from sed.proto (sedmon/sed.pb.h)")
add_library(sed_proto STATIC ${SED_PROTO_OUT}/sed.pb.cc ${SED_PROTO_OUT}/sed.pb.h)
include(GNUInstallDirs)
target_include_directories(sed_proto PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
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
