# SPDX-License-Identifier: BSD-3-Clause
add_subdirectory(policy_inference)
add_subdirectory(train_ppo)
add_subdirectory(sim_adapter)
add_subdirectory(deploy_loop)
