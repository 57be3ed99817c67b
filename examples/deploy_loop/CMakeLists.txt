# SPDX-License-Identifier: BSD-3-Clause
# Builds inside the cmoe tree, or on its own against an installed cmoe:
#   cmake -S examples/deploy_loop -B build-example -DCMAKE_PREFIX_PATH=<cmoe prefix>
cmake_minimum_required(VERSION 3.16)
project(cmoe_example_deploy_loop CXX)
if(NOT TARGET cmoe::cmoe)
  find_package(cmoe REQUIRED)
endif()
find_package(Threads REQUIRED)
add_executable(deploy_loop main.cpp)
target_link_libraries(deploy_loop PRIVATE cmoe::cmoe Threads::Threads)
if(TARGET cmoe_dev_options)
  target_link_libraries(deploy_loop PRIVATE cmoe_dev_options)
endif()
if(CMOE_BUILD_TESTS)
  add_test(NAME example_deploy_loop COMMAND deploy_loop --seconds 2)
  # a bad encoder reading at 1 s: the controller holds, then damps
  add_test(NAME example_deploy_loop_fault COMMAND deploy_loop --seconds 2 --inject-nan-at 1)
endif()
