# A private header of another target does not compile (tests/graph/private_header.cc):
#   cmake -DBUILD_DIR=... -DTARGET=... -DCONTROL=... -DHEADER=... -P private_header.cmake
# TARGET must fail, and on HEADER not being found; CONTROL (the same file given the private folder)
# must build, so that the failure is the include's and nothing else's.
execute_process(COMMAND ${CMAKE_COMMAND} --build ${BUILD_DIR} --target ${CONTROL}
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "control ${CONTROL} did not build (${rc}): the check cannot tell\n${out}\n${err}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --build ${BUILD_DIR} --target ${TARGET}
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(rc EQUAL 0)
  message(FATAL_ERROR "${TARGET} built: another target's private header ${HEADER} was reachable")
endif()
string(FIND "${out}${err}" "${HEADER}: No such file or directory" at)
if(at EQUAL -1)
  message(FATAL_ERROR "${TARGET} failed, but not on ${HEADER}:\n${out}\n${err}")
endif()
message(STATUS "${TARGET}: ${HEADER} is unreachable from outside its target, as it must be")
