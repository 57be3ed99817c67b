# SPDX-License-Identifier: BSD-3-Clause
add_executable(bench_mlp bench_mlp.cpp)
target_link_libraries(bench_mlp PRIVATE cmoe::cmoe cmoe_dev_options)
target_include_directories(bench_mlp PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
# the policy step at batch 1 (warm, cold) and batched, with LibTorch as the peer when found
add_executable(bench_policy bench_policy.cpp ${PROJECT_SOURCE_DIR}/tests/support/alloc_counter.cpp)
target_link_libraries(bench_policy PRIVATE cmoe::cmoe cmoe_dev_options)
target_include_directories(bench_policy PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests)
# the build's compiler flags, printed by the benchmark
string(TOUPPER "${CMAKE_BUILD_TYPE}" _cmoe_bt)
set(_cmoe_flags "${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}, ${CMAKE_BUILD_TYPE}: ${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${_cmoe_bt}}")
if(CMOE_NATIVE)
  string(APPEND _cmoe_flags " -march=native")
endif()
string(STRIP "${_cmoe_flags}" _cmoe_flags)
string(REPLACE "\"" "\\\"" _cmoe_flags "${_cmoe_flags}")
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/generated/bench_build_flags.hpp
     "#pragma once\n#define CMOE_BENCH_FLAGS \"${_cmoe_flags}\"\n")
target_include_directories(bench_policy PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_compile_definitions(bench_policy PRIVATE CMOE_BENCH_HAVE_FLAGS_HEADER)
find_package(Torch QUIET)
if(CMOE_BENCH_TORCH AND Torch_FOUND)
  add_library(cmoe_bench_torch_peer STATIC common/torch_peer.cpp)
  target_link_libraries(cmoe_bench_torch_peer PUBLIC cmoe::cmoe PRIVATE ${TORCH_LIBRARIES} ${CMAKE_DL_LIBS})
  target_include_directories(cmoe_bench_torch_peer PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_include_directories(cmoe_bench_torch_peer SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})
  target_link_libraries(bench_policy PRIVATE cmoe_bench_torch_peer)
  message(STATUS "cmoe: LibTorch ${Torch_VERSION} found, bench_policy runs it as its peer")
else()
  target_sources(bench_policy PRIVATE common/torch_peer_none.cpp)
  message(STATUS "cmoe: LibTorch not found or CMOE_BENCH_TORCH=OFF, bench_policy runs without it")
endif()
add_executable(bench_contrastive bench_contrastive.cpp)
target_link_libraries(bench_contrastive PRIVATE cmoe::cmoe cmoe_dev_options)
target_include_directories(bench_contrastive PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(bench_contrastive PRIVATE CMOE_BENCH_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

# PPO update throughput, with Eigen's GEMM and (when found) with OpenBLAS behind Eigen
find_package(OpenMP COMPONENTS CXX QUIET)
add_executable(bench_ppo_update bench_ppo_update.cpp)
target_link_libraries(bench_ppo_update PRIVATE cmoe::cmoe cmoe_dev_options)
target_include_directories(bench_ppo_update PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(bench_ppo_update PRIVATE CMOE_BENCH_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
if(OpenMP_CXX_FOUND)
  target_link_libraries(bench_ppo_update PRIVATE OpenMP::OpenMP_CXX)
endif()
find_library(CMOE_OPENBLAS_LIBRARY NAMES openblas)
if(CMOE_OPENBLAS_LIBRARY)
  add_executable(bench_ppo_update_blas bench_ppo_update.cpp)
  target_link_libraries(bench_ppo_update_blas PRIVATE cmoe::cmoe cmoe_dev_options ${CMOE_OPENBLAS_LIBRARY})
  target_include_directories(bench_ppo_update_blas PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(bench_ppo_update_blas PRIVATE EIGEN_USE_BLAS
                             CMOE_BENCH_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  message(STATUS "cmoe: OpenBLAS found, building bench_ppo_update_blas")
else()
  message(STATUS "cmoe: OpenBLAS not found, bench_ppo_update_blas skipped")
endif()

# PPO learning curves on ContextReach, the three variants
add_executable(bench_ppo_learning bench_ppo_learning.cpp)
target_link_libraries(bench_ppo_learning PRIVATE cmoe::cmoe cmoe_dev_options)
target_include_directories(bench_ppo_learning PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})

# the kinematic harness: environment steps per second
add_executable(bench_harness bench_harness.cpp)
target_link_libraries(bench_harness PRIVATE cmoe::cmoe cmoe_dev_options)
target_include_directories(bench_harness PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})

# the same with Eigen's products through OpenBLAS (EIGEN_USE_BLAS), held to one thread
if(CMOE_OPENBLAS_LIBRARY)
  add_executable(bench_policy_blas bench_policy.cpp ${PROJECT_SOURCE_DIR}/tests/support/alloc_counter.cpp)
  target_link_libraries(bench_policy_blas PRIVATE cmoe::cmoe cmoe_dev_options ${CMOE_OPENBLAS_LIBRARY} ${CMAKE_DL_LIBS})
  target_include_directories(bench_policy_blas PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests
                             ${CMAKE_CURRENT_BINARY_DIR}/generated)
  target_compile_definitions(bench_policy_blas PRIVATE CMOE_BENCH_HAVE_FLAGS_HEADER EIGEN_USE_BLAS CMOE_BENCH_BLAS)
  if(TARGET cmoe_bench_torch_peer)
    target_link_libraries(bench_policy_blas PRIVATE cmoe_bench_torch_peer)
  else()
    target_sources(bench_policy_blas PRIVATE common/torch_peer_none.cpp)
  endif()
endif()

# the benchmarks' own smoke run in the test suite (a few calls: they must run and agree, their
# figures mean nothing here)
if(CMOE_BUILD_TESTS)
  add_test(NAME bench_policy_smoke
           COMMAND bench_policy --calls 100 --cold-calls 10 --json ${CMAKE_CURRENT_BINARY_DIR}/bench_policy_smoke.json)
  set_tests_properties(bench_policy_smoke PROPERTIES TIMEOUT 300)
endif()
