# Installs the client component of a sedmon build into a temporary prefix, then configures, builds
# and runs a tiny consumer project against it with find_package(sedmon).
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
step(${CMAKE_COMMAND} -S ${SED_SOURCE_DIR}/tests/data/client_consumer -B ${WORK}/build -G Ninja
     -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH=${WORK}/prefix)
step(${CMAKE_COMMAND} --build ${WORK}/build -j1)
step(${WORK}/build/consumer)
