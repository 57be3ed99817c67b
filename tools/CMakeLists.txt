# SPDX-License-Identifier: BSD-3-Clause
add_executable(cmoe_inspect cmoe_inspect.cpp)
target_link_libraries(cmoe_inspect PRIVATE cmoe::cmoe cmoe_dev_options)
