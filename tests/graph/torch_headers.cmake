# Which objects were compiled with a LibTorch header, from the compiler's own dependency records
# (ninja -t deps, after a build): the daemon's main, train_sed's command line, sed_bench's main and
# its daemon-side parts (sed_bench_fleet), sed_session and sed_server must list none (their headers
# name at::Tensor at most, through ATen_fwd.h); the control, sed_eval's objects, must list some, so
# that the check sees a LibTorch header when one is there.
#   cmake -DBUILD_DIR=... -DNINJA=... -P torch_headers.cmake
execute_process(COMMAND ${NINJA} -C ${BUILD_DIR} -t deps RESULT_VARIABLE rc OUTPUT_VARIABLE deps
                ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "ninja -t deps failed (${rc}): ${err}")
endif()
# One record per object: "path.o: #deps N, deps mtime ..." then one indented line per header.
string(REPLACE ";" "," deps "${deps}")
string(REGEX REPLACE "\n([^ \n][^\n]*: #deps)" ";\\1" records "${deps}")
set(torch_header "/torch/(torch|script)\\.h|/torch/csrc/|ATen/core/TensorBody\\.h")
set(clean_objects
    "CMakeFiles/(sed_daemon|train_sed|sed_bench|sed_bench_fleet|sed_session|sed_server)\\.dir/")
set(checked 0)
set(control 0)
foreach(record ${records})
  string(REGEX MATCH "^[^:]+" object "${record}")
  if(object MATCHES "${clean_objects}" AND object MATCHES "\\.o$")
    math(EXPR checked "${checked} + 1")
    string(REGEX MATCH "[^\n]*(${torch_header})[^\n]*" hit "${record}")
    if(hit)
      string(STRIP "${hit}" hit)
      message(FATAL_ERROR "${object} was compiled with a LibTorch header: ${hit}")
    endif()
  elseif(object MATCHES "CMakeFiles/sed_eval\\.dir/" AND record MATCHES "${torch_header}")
    math(EXPR control "${control} + 1")
  endif()
endforeach()
if(checked LESS 15)
  message(FATAL_ERROR "only ${checked} objects of the daemon, train_sed, sed_bench, sed_session "
                      "and sed_server have dependency records: build first (the check would not "
                      "see them)")
endif()
if(control EQUAL 0)
  message(FATAL_ERROR "no sed_eval object lists a LibTorch header: the check would not see one")
endif()
message(STATUS "${checked} objects without a LibTorch header; ${control} sed_eval objects with one")
