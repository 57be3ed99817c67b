# SPDX-License-Identifier: BSD-3-Clause
cmake_minimum_required(VERSION 3.16)
project(cmoe VERSION 0.1.0 DESCRIPTION "Contrastive Mixture of Experts for humanoid locomotion"
        LANGUAGES CXX)

# tests, benchmarks, examples and tools are on by default only when cmoe is the top-level project
if(CMAKE_CURRENT_SOURCE_DIR STREQUAL CMAKE_SOURCE_DIR)
  set(CMOE_MAIN_PROJECT ON)
else()
  set(CMOE_MAIN_PROJECT OFF)
endif()

option(CMOE_BUILD_TESTS "Build the test suite" ${CMOE_MAIN_PROJECT})
option(CMOE_BUILD_BENCH "Build the benchmarks" ${CMOE_MAIN_PROJECT})
option(CMOE_BUILD_EXAMPLES "Build the examples" ${CMOE_MAIN_PROJECT})
option(CMOE_BUILD_TOOLS "Build the command-line tools" ${CMOE_MAIN_PROJECT})
option(CMOE_INSTALL "Generate the install target" ${CMOE_MAIN_PROJECT})
option(CMOE_HEADER_CHECK "Compile every public header on its own (part of the test build)" ON)
# directory: one translation unit per test directory; all: one for the whole suite (the least
# compile time in all and the most after a change to one test: for one-off builds, the test
# command's); OFF: one per test file
set(CMOE_UNITY_TESTS directory CACHE STRING "Unity build of the unit tests: directory, all or OFF")
set_property(CACHE CMOE_UNITY_TESTS PROPERTY STRINGS directory all OFF)
option(CMOE_ISA_TESTS "Also test the reduced-precision kernels for AVX2, SSE2 and plain loops (x86)" ON)
option(CMOE_EXTERNAL_TESTS "Test the packaging (consumer projects) and the Python tools" ON)
option(CMOE_NATIVE "Compile cmoe's own tests, benchmarks and tools with -march=native" ON)
option(CMOE_BENCH_TORCH "Run LibTorch as bench_policy's peer when CMake finds it" ON)
option(CMOE_WITH_MUJOCO "Build the MuJoCo adapter's tests, benchmark and tools when CMake finds MuJoCo" ON)
option(CMOE_WERROR "Treat warnings as errors in cmoe's own targets" OFF)
set(CMOE_SANITIZE "" CACHE STRING "Sanitizers for cmoe's own targets, e.g. address,undefined")

if(CMOE_MAIN_PROJECT AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

include(GNUInstallDirs)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.9 REQUIRED)

# ---- MuJoCo (optional): sim/mujoco_adapter.hpp's tests, benchmark and tools ----
# Debian's MuJoCo 2.2.2 package names /usr/include/libqhull_r/ among its include directories;
# without libqhull-dev that directory is missing and any target linking it fails to generate,
# so the adapter is switched off with a message instead.
set(CMOE_HAS_MUJOCO OFF)
if(CMOE_WITH_MUJOCO)
  find_package(mujoco QUIET)
  if(TARGET mujoco::mujoco)
    get_target_property(_cmoe_mj_include mujoco::mujoco INTERFACE_INCLUDE_DIRECTORIES)
    set(CMOE_HAS_MUJOCO ON)
    foreach(dir IN LISTS _cmoe_mj_include)
      if(NOT EXISTS "${dir}")
        set(CMOE_HAS_MUJOCO OFF)
        message(STATUS "cmoe: MuJoCo's package needs ${dir}, which is missing (Debian: libqhull-dev); "
                       "the MuJoCo adapter's tests are off")
      endif()
    endforeach()
    if(CMOE_HAS_MUJOCO)
      message(STATUS "cmoe: MuJoCo ${mujoco_VERSION} found: the MuJoCo adapter's tests and benchmark are on")
    endif()
  else()
    message(STATUS "cmoe: MuJoCo not found (Debian: libmujoco-dev libqhull-dev): the MuJoCo adapter's tests are off")
  endif()
endif()

# ---- the library: header-only INTERFACE target ----
add_library(cmoe INTERFACE)
add_library(cmoe::cmoe ALIAS cmoe)
target_include_directories(cmoe INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(cmoe INTERFACE cxx_std_17)
target_link_libraries(cmoe INTERFACE Eigen3::Eigen nlohmann_json::nlohmann_json)

# ---- settings for cmoe's own targets (never exported) ----
add_library(cmoe_dev_options INTERFACE)
target_compile_options(cmoe_dev_options INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang,AppleClang>:-Wall -Wextra -Wpedantic>
  $<$<AND:$<BOOL:${CMOE_WERROR}>,$<CXX_COMPILER_ID:GNU,Clang,AppleClang>>:-Werror>)
if(CMOE_NATIVE)
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag(-march=native CMOE_HAS_MARCH_NATIVE)
  if(CMOE_HAS_MARCH_NATIVE)
    target_compile_options(cmoe_dev_options INTERFACE -march=native)
  endif()
endif()
if(CMOE_SANITIZE)
  target_compile_options(cmoe_dev_options INTERFACE -fsanitize=${CMOE_SANITIZE} -fno-omit-frame-pointer
                         -fno-sanitize-recover=all)
  target_link_options(cmoe_dev_options INTERFACE -fsanitize=${CMOE_SANITIZE})
endif()

if(CMOE_BUILD_TOOLS)
  add_subdirectory(tools)
endif()
if(CMOE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(CMOE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(CMOE_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()

# ---- install and export: find_package(cmoe) ----
if(CMOE_INSTALL)
  include(CMakePackageConfigHelpers)
  set(CMOE_CMAKE_DIR ${CMAKE_INSTALL_DATADIR}/cmake/cmoe)
  install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(TARGETS cmoe EXPORT cmoeTargets)
  install(EXPORT cmoeTargets NAMESPACE cmoe:: DESTINATION ${CMOE_CMAKE_DIR})
  configure_package_config_file(cmake/cmoeConfig.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/cmoeConfig.cmake INSTALL_DESTINATION ${CMOE_CMAKE_DIR})
  # header-only: the version file must not pin the consumer's architecture
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/cmoeConfigVersion.cmake
    COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/cmoeConfig.cmake
                ${CMAKE_CURRENT_BINARY_DIR}/cmoeConfigVersion.cmake
          DESTINATION ${CMOE_CMAKE_DIR})
endif()
