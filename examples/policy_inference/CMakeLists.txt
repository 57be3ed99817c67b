# SPDX-License-Identifier: BSD-3-Clause
# Builds inside the cmoe tree, or on its own against an installed cmoe:
#   cmake -S examples/policy_inference -B build-example -DCMAKE_PREFIX_PATH=<cmoe prefix>
cmake_minimum_required(VERSION 3.16)
project(cmoe_example_policy_inference CXX)
if(NOT TARGET cmoe::cmoe)
  find_package(cmoe REQUIRED)
endif()
add_executable(policy_inference main.cpp)
target_link_libraries(policy_inference PRIVATE cmoe::cmoe)
if(TARGET cmoe_dev_options)
  target_link_libraries(policy_inference PRIVATE cmoe_dev_options)
endif()
