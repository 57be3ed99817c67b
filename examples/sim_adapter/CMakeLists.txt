# SPDX-License-Identifier: BSD-3-Clause
# Builds inside the cmoe tree, or on its own against an installed cmoe:
#   cmake -S examples/sim_adapter -B build-example -DCMAKE_PREFIX_PATH=<cmoe prefix>
cmake_minimum_required(VERSION 3.16)
project(cmoe_example_sim_adapter CXX)
if(NOT TARGET cmoe::cmoe)
  find_package(cmoe REQUIRED)
endif()
add_executable(sim_adapter main.cpp)
target_link_libraries(sim_adapter PRIVATE cmoe::cmoe)
if(TARGET cmoe_dev_options)
  target_link_libraries(sim_adapter PRIVATE cmoe_dev_options)
endif()
if(CMOE_BUILD_TESTS)
  add_test(NAME example_sim_adapter COMMAND sim_adapter)
endif()
