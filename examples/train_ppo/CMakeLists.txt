# SPDX-License-Identifier: BSD-3-Clause
# Builds inside the cmoe tree, or on its own against an installed cmoe:
#   cmake -S examples/train_ppo -B build-example -DCMAKE_PREFIX_PATH=<cmoe prefix>
cmake_minimum_required(VERSION 3.16)
project(cmoe_example_train_ppo CXX)
if(NOT TARGET cmoe::cmoe)
  find_package(cmoe REQUIRED)
endif()
add_executable(train_ppo main.cpp)
target_link_libraries(train_ppo PRIVATE cmoe::cmoe)
if(TARGET cmoe_dev_options)
  target_link_libraries(train_ppo PRIVATE cmoe_dev_options)
endif()
