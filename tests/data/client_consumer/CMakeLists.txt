# A robot project using the installed sedmon client (tests/infer/install_consumer_test.cmake).
cmake_minimum_required(VERSION 3.18)
project(sedmon_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(sedmon 0.1 REQUIRED)
add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE sedmon::sed_client)
