# SPDX-License-Identifier: BSD-3-Clause
add_executable(bench_mlp bench_mlp.cpp)
target_link_libraries(bench_mlp PRIVATE cmoe::cmoe cmoe_dev_options)
target_include_directories(bench_mlp PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
add_executable(bench_policy bench_policy.cpp)
target_link_libraries(bench_policy PRIVATE cmoe::cmoe cmoe_dev_options)
target_include_directories(bench_policy PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
