# Installs the client component of a sedmon build into a temporary prefix, then configures, builds
# and runs a tiny consumer project against it with find_package(sedmon): headers under
# include/sedmon/, the target sedmon::client, and nothing of LibTorch (the consumer cannot find it,
# and its main.cc fails to compile if LibTorch's include path reached it).
#   cmake -DSED_BINARY_DIR=... -DSED_SOURCE_DIR=... -DWORK=... -P install_consumer_test.cmake
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})
function(step)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  message(STATUS "${out}")
endfunction()
step(${CMAKE_COMMAND} --install ${SED_BINARY_DIR} --prefix ${WORK}/prefix --component client)
foreach(header client.h reconnecting_client.h reconnect.h status.h frame_codec.h limits.h sed.pb.h)
  if(NOT EXISTS ${WORK}/prefix/include/sedmon/${header})
    message(FATAL_ERROR "the client package has no include/sedmon/${header}")
  endif()
endforeach()
if(EXISTS ${WORK}/prefix/include/infer OR EXISTS ${WORK}/prefix/include/proto
   OR EXISTS ${WORK}/prefix/include/sedmon/infer)
  message(FATAL_ERROR "the client package installs headers outside include/sedmon/")
endif()
file(GLOB_RECURSE exported ${WORK}/prefix/*/sedmonTargets*.cmake)
if(NOT exported)
  message(FATAL_ERROR "the client package has no sedmonTargets.cmake")
endif()
foreach(f ${exported})
  file(STRINGS ${f} torch_lines REGEX "torch|c10|Torch")
  if(torch_lines)
    message(FATAL_ERROR "${f} refers to LibTorch:\n${torch_lines}")
  endif()
endforeach()
step(${CMAKE_COMMAND} -S ${SED_SOURCE_DIR}/tests/data/client_consumer -B ${WORK}/build -G Ninja
     -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH=${WORK}/prefix)
step(${CMAKE_COMMAND} --build ${WORK}/build -j1)
step(${WORK}/build/consumer)
