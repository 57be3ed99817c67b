# SPDX-License-Identifier: BSD-3-Clause
foreach(tool cmoe_inspect cmoe_run cmoe_terrain_gallery cmoe_benchmark cmoe_embed)
  add_executable(${tool} ${tool}.cpp)
  target_link_libraries(${tool} PRIVATE cmoe::cmoe cmoe_dev_options)
endforeach()
# cmoe_benchmark --sim mujoco|both, when MuJoCo is found
if(CMOE_HAS_MUJOCO)
  target_link_libraries(cmoe_benchmark PRIVATE mujoco::mujoco)
  target_compile_definitions(cmoe_benchmark PRIVATE CMOE_TOOLS_HAVE_MUJOCO)
endif()
