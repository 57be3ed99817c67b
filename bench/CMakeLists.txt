# SPDX-License-Identifier: BSD-3-Clause
add_executable(bench_mlp bench_mlp.cpp)
target_link_libraries(bench_mlp PRIVATE cmoe::cmoe cmoe_dev_options)
target_include_directories(bench_mlp PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
add_executable(bench_policy bench_policy.cpp)
target_link_libraries(bench_policy PRIVATE cmoe::cmoe cmoe_dev_options)
target_include_directories(bench_policy PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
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
