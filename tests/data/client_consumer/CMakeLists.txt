# A robot project using the installed sedmon client (tests/infer/install_consumer_test.cmake).
# LibTorch is made unfindable: the client package must not need it.
cmake_minimum_required(VERSION 3.18)
project(sedmon_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_DISABLE_FIND_PACKAGE_Torch ON)
find_package(sedmon 0.1 REQUIRED)
add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE sedmon::client)
