# One GoogleTest binary per source folder; tests/<folder>/<file>_test.cc tests <folder>/<file>.cc.
# Real files written by OpenFace 2.x, openSMILE and ELAN 2.8 (not UE-HRI; see data/real/README.md),
# committed so that a clone is self-contained.
set(SED_FIXTURES_DIR "${CMAKE_CURRENT_SOURCE_DIR}/data/real" CACHE PATH
    "real OpenFace / openSMILE / ELAN files for the parser tests")
set(SED_TEST_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/data")

# What each binary links: the libraries its tests exercise (tests/infer holds the tests of every
# target of infer/), and the private folders of those whose private headers it tests.
set(SED_TESTS_LINK_infer sed_base sed_cli sed_wire sed_client sed_features sed_kernel sed_scoring
    sed_torchscript sed_session sed_server)
set(SED_TESTS_PRIVATE_infer ${SED_SOURCE_ROOT}/infer/server)
set(SED_TESTS_LINK_models sed_models)
set(SED_TESTS_PRIVATE_models ${SED_SOURCE_ROOT}/models)
set(SED_TESTS_LINK_train sed_corpus sed_synth sed_eval)
set(SED_TESTS_PRIVATE_train ${SED_SOURCE_ROOT}/train/corpus)
set(SED_TESTS_LINK_tools sed_live sed_bench_fleet)
set(SED_TESTS_PRIVATE_tools ${SED_SOURCE_ROOT}/tools/live ${SED_SOURCE_ROOT}/tools/bench)
foreach(folder infer models train tools)
  file(GLOB tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cc)
  if(NOT tests)
    continue()
  endif()
  add_executable(sed_${folder}_tests ${tests})
  target_link_libraries(sed_${folder}_tests PRIVATE ${SED_TESTS_LINK_${folder}}
                        GTest::gtest GTest::gmock GTest::gtest_main)
  # The source root for the shared test helpers ("tests/status_testing.h"), never for a library's
  # header: those are reached through the libraries' own include folders.
  target_include_directories(sed_${folder}_tests PRIVATE ${SED_SOURCE_ROOT}
                             ${SED_TESTS_PRIVATE_${folder}})
  target_compile_definitions(sed_${folder}_tests PRIVATE
    SED_FIXTURES_DIR="${SED_FIXTURES_DIR}" SED_TEST_DATA_DIR="${SED_TEST_DATA_DIR}"
    SED_BINARY_DIR="${CMAKE_BINARY_DIR}" SED_BIN_DIR="${SED_BIN_DIR}" SED_PYTHON_DIR="${SED_PYTHON_DIR}")
  # One ctest per binary: every process loads LibTorch (about a second), so one process per test case
  # would cost more than the tests. --output-on-failure shows GoogleTest's own per-test report.
  add_test(NAME sed_${folder}_tests COMMAND sed_${folder}_tests --gtest_brief=1)
  set_tests_properties(sed_${folder}_tests PROPERTIES TIMEOUT 900)
endforeach()
foreach(folder infer models train)
  sed_torch_pch(sed_${folder}_tests)
endforeach()
# tests/train/plots_test.cc reads the pictures' pixels back (a model's colour in two pictures).
if(TARGET sed_train_tests)
  target_link_libraries(sed_train_tests PRIVATE opencv_core opencv_imgcodecs)
  target_include_directories(sed_train_tests SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
endif()

# tests/infer/fast_scorer_test.cc trains and exports tiny models of every kind in-process (18 of
# them; a train_sed process each would cost a LibTorch start-up each): the test, not sed_scoring,
# depends on sed_models.
if(TARGET sed_infer_tests)
  target_link_libraries(sed_infer_tests PRIVATE sed_models)
  # The daemon tests' model, compiled once (tests/infer/untrained_model.h).
  target_sources(sed_infer_tests PRIVATE infer/untrained_model.cc)
endif()

# Python-side tests (tests/python/*_test.py), run with the system interpreter and Debian's packages.
file(GLOB SED_PY_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/python/*_test.py)
foreach(py ${SED_PY_TESTS})
  get_filename_component(name ${py} NAME_WE)
  add_test(NAME python.${name} COMMAND ${Python3_EXECUTABLE} ${py})
  set_tests_properties(python.${name} PROPERTIES
    ENVIRONMENT "SED_BINARY_DIR=${CMAKE_BINARY_DIR};SED_BIN_DIR=${SED_BIN_DIR};SED_PYTHON_DIR=${SED_PYTHON_DIR};SED_SOURCE_DIR=${SED_SOURCE_ROOT};SED_FIXTURES_DIR=${SED_FIXTURES_DIR}"
    TIMEOUT 900)
endforeach()

# tests/infer/daemon_process_test.cc and daemon_fault_test.cc run the real binaries, through the
# daemon child process of tools/daemon_process/include/sedmon/daemon_process.h (shared with sed_bench); tests/train/sweep_test.cc
# kills and reruns train_sed.
if(TARGET sed_infer_tests AND TARGET sed_replay)
  add_dependencies(sed_infer_tests sed_daemon sed_replay train_sed)
  target_link_libraries(sed_infer_tests PRIVATE sed_daemon_process)
endif()
if(TARGET sed_train_tests AND TARGET train_sed)
  add_dependencies(sed_train_tests train_sed)
  target_link_libraries(sed_train_tests PRIVATE sed_daemon_process)
endif()

# The installed client package works for a consumer project (find_package(sedmon)).
if(TARGET sed_client)
  add_test(NAME sed_client_install
    COMMAND ${CMAKE_COMMAND} -DSED_BINARY_DIR=${CMAKE_BINARY_DIR} -DSED_SOURCE_DIR=${SED_SOURCE_ROOT}
            -DWORK=${CMAKE_BINARY_DIR}/test_tmp/client_install
            -P ${CMAKE_CURRENT_SOURCE_DIR}/infer/install_consumer_test.cmake)
  set_tests_properties(sed_client_install PROPERTIES TIMEOUT 300)
endif()

# The target graph is checked, not only drawn (docs/architecture.md). Each check has a negative
# control that must see what the check forbids, so that a check that can no longer fail fails.
# 1. sed_features, and sed_session with the scoring interface under it, compile and link without
#    LibTorch's include path or libraries: programs that link only them, built by the test (not by
#    `all`, so that the rest of the build does not hide the failure), and their control built
#    against sed_torchscript, which must see LibTorch.
add_executable(sed_graph_features_only EXCLUDE_FROM_ALL graph/features_without_torch.cc)
target_link_libraries(sed_graph_features_only PRIVATE sed_features)
add_executable(sed_graph_session_only EXCLUDE_FROM_ALL graph/features_without_torch.cc)
target_link_libraries(sed_graph_session_only PRIVATE sed_session)
target_compile_definitions(sed_graph_session_only PRIVATE SED_WITH_SESSION)
add_executable(sed_graph_torch_control EXCLUDE_FROM_ALL graph/features_without_torch.cc)
target_link_libraries(sed_graph_torch_control PRIVATE sed_features sed_torchscript)
target_compile_definitions(sed_graph_torch_control PRIVATE SED_EXPECT_TORCH)
add_test(NAME graph.features_without_torch
  COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR}
          --target sed_graph_features_only sed_graph_session_only sed_graph_torch_control)
add_test(NAME graph.features_without_torch_runs COMMAND sed_graph_features_only)
add_test(NAME graph.session_without_torch_runs COMMAND sed_graph_session_only)
set_tests_properties(graph.features_without_torch PROPERTIES TIMEOUT 300 FIXTURES_SETUP sed_graph_built)
set_tests_properties(graph.features_without_torch_runs graph.session_without_torch_runs
                     PROPERTIES FIXTURES_REQUIRED sed_graph_built)
# 1b. A private header of another target does not compile: a program linking sed_server that
#     includes its private "metrics_text.h" must fail on exactly that include, and the control
#     (the same file with infer/server on its include path, as sed_server's own sources have it)
#     must build.
add_executable(sed_graph_private_header EXCLUDE_FROM_ALL graph/private_header.cc)
target_link_libraries(sed_graph_private_header PRIVATE sed_server)
add_executable(sed_graph_private_control EXCLUDE_FROM_ALL graph/private_header.cc)
target_link_libraries(sed_graph_private_control PRIVATE sed_server)
target_include_directories(sed_graph_private_control PRIVATE ${SED_SOURCE_ROOT}/infer/server)
add_test(NAME graph.private_header_unreachable
  COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DTARGET=sed_graph_private_header
          -DCONTROL=sed_graph_private_control -DHEADER=metrics_text.h
          -P ${CMAKE_CURRENT_SOURCE_DIR}/graph/private_header.cmake)
set_tests_properties(graph.private_header_unreachable PROPERTIES TIMEOUT 300)
# 1c. The daemon's main, train_sed's command line, sed_bench's main and sed_session/sed_server
#     compile without any LibTorch header, read from the compiler's own dependency records (ninja -t deps); the
#     control is sed_eval, whose sources must list them.
if(CMAKE_GENERATOR STREQUAL "Ninja")
  add_test(NAME graph.no_torch_headers
    COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DNINJA=${CMAKE_MAKE_PROGRAM}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/graph/torch_headers.cmake)
endif()
# These checks run the build tool in this build folder, which two at once must not do: one at a
# time (ctest -j runs the rest beside them).
set_tests_properties(graph.features_without_torch graph.private_header_unreachable
                     PROPERTIES RESOURCE_LOCK sed_build_folder)
if(TEST graph.no_torch_headers)
  set_tests_properties(graph.no_torch_headers PROPERTIES RESOURCE_LOCK sed_build_folder)
endif()
# 2. The binaries carry only their layers, seen in their symbols: train_sed no daemon (sed::Server),
#    sed_replay no LibTorch and no OpenCV (a robot links the client and the corpus reader),
#    sed_stream not even the corpus reader (the live bridge links the client and sed_live only).
set(SED_GRAPH_SYMBOLS ${CMAKE_CURRENT_SOURCE_DIR}/graph/binary_symbols.cmake)
set(SED_TORCH_OR_CV "[ <,(&*](c10|torch|cv)::")
foreach(check "train_sed_without_server;train_sed;sed::Server;absent"
              "control.sed_daemon_with_server;sed_daemon;sed::Server;present"
              "sed_replay_without_torch_or_opencv;sed_replay;${SED_TORCH_OR_CV};absent"
              "sed_stream_without_torch_or_opencv;sed_stream;${SED_TORCH_OR_CV};absent"
              "sed_stream_without_corpus;sed_stream;sed::(ParseOpenFaceCsv|LoadInteraction);absent"
              "control.sed_replay_with_corpus;sed_replay;sed::(ParseOpenFaceCsv|LoadInteraction);present"
              "control.train_sed_with_torch;train_sed;${SED_TORCH_OR_CV};present")
  list(GET check 0 name)
  list(GET check 1 binary)
  list(GET check 2 pattern)
  list(GET check 3 expect)
  add_test(NAME graph.${name}
    COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DBINARY=$<TARGET_FILE:${binary}>
            "-DPATTERN=${pattern}" -DEXPECT=${expect} -P ${SED_GRAPH_SYMBOLS})
endforeach()

# 3. The AVX2 build of the cell kernel shares no symbol with the rest of the program (an Eigen
#    template compiled for AVX2 could otherwise be kept for the generic build too).
if(TARGET sed_kernel AND CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  add_test(NAME graph.kernel_isa_symbols COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/graph/kernel_symbols.sh
           ${CMAKE_NM} $<TARGET_FILE:sed_kernel>)
endif()

# tools/setup.sh configures a build folder again when SED_CMAKE_ARGS or SED_BUILD_TYPE changed (cmake
# stubbed: a second, no real build folder).
add_test(NAME setup_reconfigure COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/setup_reconfigure_test.sh)
set_tests_properties(setup_reconfigure PROPERTIES TIMEOUT 60)

# Several daemons behind a real HAProxy, one killed mid-run, then a rolling SIGHUP (tools/scaleout.sh
# --short: 2 daemons, 20 robots; counts, not timings). The full run's figures are in
# docs/deployment.md.
add_test(NAME scaleout_short
  COMMAND bash ${SED_SOURCE_ROOT}/tools/scaleout.sh --short --build ${CMAKE_BINARY_DIR})
set_tests_properties(scaleout_short PROPERTIES TIMEOUT 300)

# Formatting: every C++ file as clang-format makes it with the committed .clang-format (seconds).
add_test(NAME format COMMAND bash ${SED_SOURCE_ROOT}/tools/check_format.sh)
set_tests_properties(format PROPERTIES TIMEOUT 120)

# Start the longest tests first. ctest orders a run by the times it measured before
# (Testing/Temporary/CTestCostData.txt), which a fresh clone does not have: it then ran the tests in
# the order above, the longest among the last, and left a core idle at the end (510 s against 431 s
# for the same suite with measured costs, session 20). COST is that order's seed: each test's
# seconds in a measured run, rounded; ctest's own figures replace them after the first run.
set(sed_test_costs
  python.netfault_test 111  sed_infer_tests 58  python.small_study_test 56
  python.restart_test 53  python.live_page_test 52  scaleout_short 47  python.sed_stream_test 40
  python.cli_conventions_test 39  python.cv_predict_test 37  python.package_test 31  python.sed_bench_fleet_test 29
  python.readme_examples_test 29  format 27  sed_train_tests 26  python.sedmon_client_test 24
  python.small_data_options_test 19  python.stopping_sensitivity_test 18  sed_models_tests 18
  python.observer_test 17  python.session_fanout_test 15)
while(sed_test_costs)
  list(POP_FRONT sed_test_costs name cost)
  if(TEST ${name})
    set_tests_properties(${name} PROPERTIES COST ${cost})
  endif()
endwhile()

# Most tests keep a core busy; a few mostly wait: fleets at the real rate, timeouts inside network
# namespaces, a browser (0.1-0.4 of a core each, measured with the machine otherwise idle). Under
# `ctest -j nproc` a waiting test held a core's place for up to 109 s. tools/test.sh therefore
# gives ctest a resource spec of nproc "cores" (written here) and -j nproc + 2: each busy test takes
# one core (two for the ones that run two threads) and the waiting ones none, so that at most two
# of them wait beside the busy tests. A plain `ctest -j N` ignores RESOURCE_GROUPS and runs as
# before.
cmake_host_system_information(RESULT sed_cores QUERY NUMBER_OF_LOGICAL_CORES)
file(WRITE ${CMAKE_BINARY_DIR}/ctest_resources.json
     "{\"version\": {\"major\": 1, \"minor\": 0},\n"
     " \"local\": [{\"cores\": [{\"id\": \"0\", \"slots\": ${sed_cores}}]}]}\n")
set(sed_waiting_tests
  python.netfault_test python.live_page_test scaleout_short python.restart_test
  python.sed_stream_test python.observer_test python.sed_bench_fleet_test
  python.stream_notice_test python.http_test python.session_fanout_test)
set(sed_two_thread_tests
  python.small_study_test python.stopping_sensitivity_test python.cli_conventions_test)
get_property(sed_all_tests DIRECTORY PROPERTY TESTS)
foreach(name ${sed_waiting_tests} ${sed_two_thread_tests})
  if(NOT name IN_LIST sed_all_tests)
    message(FATAL_ERROR "tests/CMakeLists.txt: '${name}' is listed for the resource spec but no such test")
  endif()
endforeach()
foreach(name ${sed_all_tests})
  if(name IN_LIST sed_waiting_tests)
    continue()
  elseif(name IN_LIST sed_two_thread_tests AND sed_cores GREATER 1)
    set_tests_properties(${name} PROPERTIES RESOURCE_GROUPS "cores:2")
  else()
    set_tests_properties(${name} PROPERTIES RESOURCE_GROUPS "cores:1")
  endif()
endforeach()
