# Checks what a linked binary contains, by its symbols (nm -C), to prove an edge of the target
# graph absent (train_sed has no sed::Server; sed_replay has no LibTorch or OpenCV) or present (the
# negative controls: sed_daemon has sed::Server, train_sed has c10::, so the patterns match real
# symbols and the absent checks can fail).
#   cmake -DNM=nm -DBINARY=path -DPATTERN=regex -DEXPECT=absent|present -P binary_symbols.cmake
execute_process(COMMAND ${NM} -C ${BINARY} RESULT_VARIABLE rc OUTPUT_VARIABLE symbols
                ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${NM} -C ${BINARY} failed (${rc}): ${err}")
endif()
string(REGEX MATCHALL "[^\n]*(${PATTERN})[^\n]*" hits "${symbols}")
list(LENGTH hits count)
if(EXPECT STREQUAL "absent" AND count GREATER 0)
  list(SUBLIST hits 0 5 first)
  string(REPLACE ";" "\n  " first "${first}")
  message(FATAL_ERROR "${BINARY} has ${count} symbols matching '${PATTERN}', e.g.\n  ${first}")
elseif(EXPECT STREQUAL "present" AND count EQUAL 0)
  message(FATAL_ERROR "${BINARY} has no symbol matching '${PATTERN}': the check would not see it")
endif()
message(STATUS "${BINARY}: ${count} symbols matching '${PATTERN}' (expected ${EXPECT})")
