# Checks what a linked binary contains, by its symbols (nm -C), to prove an edge of the target
# graph absent (train_sed has no sed::Server; sed_replay has no LibTorch or OpenCV) or present (the
# negative controls: sed_daemon has sed::Server, train_sed has c10::, so the patterns match real
# symbols and the absent checks can fail).
#   cmake -DNM=nm -DBINARY=path -DPATTERN=regex -DEXPECT=absent|present -P binary_symbols.cmake
# PATTERN is an extended regular expression, matched by grep: CMake's own regex over nm's whole
# output took 35 s for sed_daemon (it backtracks through every line), grep a fraction of a second.
find_program(GREP grep REQUIRED)
execute_process(COMMAND ${NM} -C ${BINARY} COMMAND ${GREP} -E -- "${PATTERN}"
                RESULTS_VARIABLE rcs OUTPUT_VARIABLE hits ERROR_VARIABLE err)
list(GET rcs 0 nm_rc)
list(GET rcs 1 grep_rc)
if(NOT nm_rc EQUAL 0 OR grep_rc GREATER 1)
  message(FATAL_ERROR "${NM} -C ${BINARY} | grep -E '${PATTERN}' failed (${rcs}): ${err}")
endif()
string(REGEX MATCHALL "\n" newlines "${hits}")
list(LENGTH newlines count)
if(EXPECT STREQUAL "absent" AND count GREATER 0)
  execute_process(COMMAND ${NM} -C ${BINARY} COMMAND ${GREP} -E -m 5 -- "${PATTERN}" OUTPUT_VARIABLE first)
  message(FATAL_ERROR "${BINARY} has ${count} symbols matching '${PATTERN}', e.g.\n${first}")
elseif(EXPECT STREQUAL "present" AND count EQUAL 0)
  message(FATAL_ERROR "${BINARY} has no symbol matching '${PATTERN}': the check would not see it")
endif()
message(STATUS "${BINARY}: ${count} symbols matching '${PATTERN}' (expected ${EXPECT})")
