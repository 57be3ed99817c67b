# SPDX-License-Identifier: BSD-3-Clause
foreach(tool cmoe_inspect cmoe_run cmoe_terrain_gallery cmoe_benchmark cmoe_embed)
  add_executable(${tool} ${tool}.cpp)
  target_link_libraries(${tool} PRIVATE cmoe::cmoe cmoe_dev_options)
endforeach()
