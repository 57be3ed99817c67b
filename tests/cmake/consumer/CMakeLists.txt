# SPDX-License-Identifier: BSD-3-Clause
# A tiny project that uses cmoe as a user would: after install (find_package) or vendored
# (add_subdirectory).
cmake_minimum_required(VERSION 3.16)
project(cmoe_consumer CXX)

set(CMOE_CONSUMER_MODE "find_package" CACHE STRING "find_package or add_subdirectory")
if(CMOE_CONSUMER_MODE STREQUAL "find_package")
  find_package(cmoe 0.1 REQUIRED)
else()
  add_subdirectory(${CMOE_SOURCE_DIR} cmoe)
  # a vendored cmoe must not add its tests, benchmarks, examples or tools
  foreach(t cmoe_tests cmoe_header_check)
    if(TARGET ${t})
      message(FATAL_ERROR "add_subdirectory(cmoe) added its own target ${t}")
    endif()
  endforeach()
endif()

add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE cmoe::cmoe)
