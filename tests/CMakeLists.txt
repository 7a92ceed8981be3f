# One GoogleTest binary per library folder; tests/<folder>/<file>_test.cc tests <folder>/<file>.cc.
# Real files written by OpenFace 2.x, openSMILE and ELAN 2.8 (not UE-HRI; see data/real/README.md),
# committed so that a clone is self-contained.
set(SED_FIXTURES_DIR "${CMAKE_CURRENT_SOURCE_DIR}/data/real" CACHE PATH
    "real OpenFace / openSMILE / ELAN files for the parser tests")
set(SED_TEST_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/data")

foreach(folder infer models train)
  file(GLOB tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cc)
  if(NOT tests)
    continue()
  endif()
  add_executable(sed_${folder}_tests ${tests})
  target_link_libraries(sed_${folder}_tests PRIVATE sed_${folder} GTest::gtest GTest::gmock GTest::gtest_main)
  target_compile_definitions(sed_${folder}_tests PRIVATE
    SED_FIXTURES_DIR="${SED_FIXTURES_DIR}" SED_TEST_DATA_DIR="${SED_TEST_DATA_DIR}"
    SED_BINARY_DIR="${CMAKE_BINARY_DIR}" SED_PYTHON_DIR="${SED_PYTHON_DIR}")
  # One ctest per binary: every process loads LibTorch (about a second), so one process per test case
  # would cost more than the tests. --output-on-failure shows GoogleTest's own per-test report.
  add_test(NAME sed_${folder}_tests COMMAND sed_${folder}_tests --gtest_brief=1)
  set_tests_properties(sed_${folder}_tests PROPERTIES TIMEOUT 900)
endforeach()

# tests/infer/fast_scorer_test.cc trains and exports tiny models of every kind in-process (18 of
# them; a train_sed process each would cost a LibTorch start-up each): the test, not sed_infer,
# depends on sed_models.
if(TARGET sed_infer_tests)
  target_link_libraries(sed_infer_tests PRIVATE sed_models)
endif()

# Python-side tests (tests/python/*_test.py), run with the system interpreter and Debian's packages.
file(GLOB SED_PY_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/python/*_test.py)
foreach(py ${SED_PY_TESTS})
  get_filename_component(name ${py} NAME_WE)
  add_test(NAME python.${name} COMMAND ${Python3_EXECUTABLE} ${py})
  set_tests_properties(python.${name} PROPERTIES
    ENVIRONMENT "SED_BINARY_DIR=${CMAKE_BINARY_DIR};SED_PYTHON_DIR=${SED_PYTHON_DIR};SED_SOURCE_DIR=${SED_SOURCE_ROOT};SED_FIXTURES_DIR=${SED_FIXTURES_DIR}"
    TIMEOUT 900)
endforeach()

# tests/infer/daemon_process_test.cc and daemon_fault_test.cc run the real binaries, through the
# daemon child process of tools/daemon_process.h (shared with sed_bench); tests/train/sweep_test.cc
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
