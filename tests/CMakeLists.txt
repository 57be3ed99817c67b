# SPDX-License-Identifier: BSD-3-Clause
find_package(doctest REQUIRED)
include(doctest)

set(CMOE_TEST_TMP_DIR ${CMAKE_CURRENT_BINARY_DIR}/tmp)
file(MAKE_DIRECTORY ${CMOE_TEST_TMP_DIR})

# CTest discovery splits test names on ';' and groups on '[' ']': keep them out of names
file(GLOB_RECURSE CMOE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(f IN LISTS CMOE_TEST_SOURCES)
  file(STRINGS ${f} bad_names REGEX "TEST_CASE[A-Z_]*\\(\"[^\"]*(;|\\[|\\])")
  if(bad_names)
    message(FATAL_ERROR "${f}: a test name holds ';', '[' or ']': ${bad_names}")
  endif()
endforeach()

# the doctest main, compiled once for every executable that runs doctest's own main
add_library(cmoe_test_main OBJECT main.cpp)
target_link_libraries(cmoe_test_main PRIVATE cmoe_dev_options doctest::doctest)

# ---- the unit tests: one file per public header, mirroring include/cmoe/ ----
add_executable(cmoe_tests
  support/alloc_counter.cpp
  support/network_fixture.cpp
  analysis/gate_recording.cpp
  analysis/specialisation.cpp
  core/angle.cpp
  core/rng.cpp
  core/sincos.cpp
  core/status.cpp
  core/version.cpp
  deploy/controller.cpp
  deploy/embedded_view.cpp
  deploy/handoff.cpp
  contrastive/sinkhorn.cpp
  contrastive/swav_loss.cpp
  nn/activation.cpp
  nn/adam.cpp
  nn/gaussian.cpp
  nn/grad_clip.cpp
  nn/linear.cpp
  nn/mlp.cpp
  nn/normalize.cpp
  nn/normalizer.cpp
  nn/parameters.cpp
  nn/reduced_precision.cpp
  estimators/state_estimator.cpp
  estimators/terrain_estimator.cpp
  moe/gate.cpp
  moe/mixture.cpp
  policy/actor_critic.cpp
  policy/observation.cpp
  io/checkpoint_formats.cpp
  io/deploy_formats.cpp
  io/model_file.cpp
  io/policy_formats.cpp
  io/reward_formats.cpp
  realtime/alloc.cpp
  rl/cmoe_ppo.cpp
  reward/terms.cpp
  robot/description.cpp
  robot/robot_state.cpp
  rl/context_reach.cpp
  rl/gae.cpp
  rl/ppo.cpp
  rl/rollout_storage.cpp
  rl/runner.cpp
  sim/gait_expert.cpp
  sim/kinematic_harness.cpp
  sim/locomotion_task.cpp
  sim/mujoco_model.cpp
  sim/reactive_gait.cpp
  sim/scripted_gait.cpp
  sim/shooting_label.cpp
  sim/vec_env.cpp
  terrain/elevation_map.cpp
  terrain/generators.cpp
  terrain/height_noise.cpp
  terrain/heightfield.cpp
  terrain/image.cpp
  tools/cmoe_run.cpp)
target_link_libraries(cmoe_tests PRIVATE cmoe_test_main cmoe::cmoe cmoe_dev_options doctest::doctest)
target_compile_definitions(cmoe_tests PRIVATE
  CMOE_GOLDEN_DIR="${CMAKE_CURRENT_SOURCE_DIR}/golden"
  CMOE_TEST_TMP_DIR="${CMOE_TEST_TMP_DIR}"
  CMOE_PROJECT_VERSION="${PROJECT_VERSION}")
if(TARGET cmoe_run)
  target_compile_definitions(cmoe_tests PRIVATE CMOE_RUN_PATH="$<TARGET_FILE:cmoe_run>")
  add_dependencies(cmoe_tests cmoe_run)
endif()
if(CMOE_SANITIZE)
  # sanitizers intercept malloc themselves; the counting replacement is left out there
  target_compile_definitions(cmoe_tests PRIVATE CMOE_NO_ALLOC_COUNTER)
endif()
# unity build (CMOE_UNITY_TESTS): the test files share the instantiations of the library's
# templates (the harness's, the networks', nlohmann/json's), which take most of the compile
# time. One translation unit per test directory builds in about half the time of one per file;
# one for the whole suite in about a third of that again (g++ -O1: 238 s against 570 s of CPU
# time; clang with the sanitizers: 289 s against 1000 s)
# (a true boolean, the option's values before it took names, means directory)
string(TOUPPER "${CMOE_UNITY_TESTS}" _cmoe_unity)
if(_cmoe_unity MATCHES "^(ON|YES|Y|TRUE|1|DIRECTORY)$")
  set(_cmoe_unity directory)
elseif(_cmoe_unity STREQUAL "ALL")
  set(_cmoe_unity all)
endif()
if(_cmoe_unity STREQUAL "directory" OR _cmoe_unity STREQUAL "all")
  set_target_properties(cmoe_tests PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE GROUP)
  get_target_property(srcs cmoe_tests SOURCES)
  foreach(f IN LISTS srcs)
    get_filename_component(dir ${f} DIRECTORY)
    if(dir STREQUAL "" OR dir STREQUAL "support")
      set_source_files_properties(${f} PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
    elseif(_cmoe_unity STREQUAL "all")
      set_source_files_properties(${f} PROPERTIES UNITY_GROUP all)
    else()
      set_source_files_properties(${f} PROPERTIES UNITY_GROUP ${dir})
    endif()
  endforeach()
elseif(NOT _cmoe_unity MATCHES "^(OFF|NO|N|FALSE|0|)$")
  message(FATAL_ERROR "CMOE_UNITY_TESTS: directory, all or OFF, not '${CMOE_UNITY_TESTS}'")
endif()
doctest_discover_tests(cmoe_tests)

# ---- the reduced-precision kernels on every instruction set (x86: AVX-512 and AVX2 where the
# machine runs them, SSE2; and the plain loops), where the unit tests above run the one the
# build targets (-march=native: the widest the machine has) ----
if(CMOE_ISA_TESTS AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64|amd64")
  # SSE2 is the baseline: without -march=native the unit tests above already run its kernel
  set(_cmoe_rp_isas portable)
  if(CMOE_NATIVE)
    list(APPEND _cmoe_rp_isas sse2)
  endif()
  include(CheckCXXSourceRuns)
  set(CMAKE_REQUIRED_FLAGS "-mavx2 -mfma")
  check_cxx_source_runs("#include <immintrin.h>
    int main() { __m256 a = _mm256_set1_ps(1.0f); a = _mm256_fmadd_ps(a, a, a);
                 return _mm256_cvtss_f32(a) == 2.0f ? 0 : 1; }" CMOE_MACHINE_RUNS_AVX2)
  unset(CMAKE_REQUIRED_FLAGS)
  if(CMOE_MACHINE_RUNS_AVX2)
    list(APPEND _cmoe_rp_isas avx2)
  endif()
  set(CMAKE_REQUIRED_FLAGS "-mavx512f -mavx512dq")
  check_cxx_source_runs("#include <immintrin.h>
    int main() { __m512 a = _mm512_insertf32x8(_mm512_set1_ps(1.0f), _mm256_set1_ps(2.0f), 1);
                 return _mm512_reduce_add_ps(a) == 24.0f ? 0 : 1; }" CMOE_MACHINE_RUNS_AVX512)
  unset(CMAKE_REQUIRED_FLAGS)
  if(CMOE_MACHINE_RUNS_AVX512)
    list(APPEND _cmoe_rp_isas avx512)
  endif()
  set(_cmoe_rp_flags_sse2 -mno-avx512f -mno-avx2 -mno-fma -mno-avx)
  set(_cmoe_rp_flags_avx2 -mavx2 -mfma -mno-avx512f)
  set(_cmoe_rp_flags_avx512 -mavx512f -mavx512dq -mavx2 -mfma)
  foreach(isa IN LISTS _cmoe_rp_isas)
    add_executable(cmoe_tests_rp_${isa} nn/reduced_precision.cpp)
    target_link_libraries(cmoe_tests_rp_${isa} PRIVATE cmoe_test_main cmoe::cmoe cmoe_dev_options doctest::doctest)
    target_compile_definitions(cmoe_tests_rp_${isa} PRIVATE CMOE_GOLDEN_DIR="${CMAKE_CURRENT_SOURCE_DIR}/golden")
    target_compile_options(cmoe_tests_rp_${isa} PRIVATE ${_cmoe_rp_flags_${isa}})
    add_test(NAME reduced_precision_${isa} COMMAND cmoe_tests_rp_${isa})
  endforeach()
  target_compile_definitions(cmoe_tests_rp_portable PRIVATE CMOE_REDUCED_PRECISION_PORTABLE)
endif()

# ---- the benchmark tool: a short run writes its JSON; bad arguments are refused ----
if(TARGET cmoe_benchmark)
  add_test(NAME tool_cmoe_benchmark
           COMMAND cmoe_benchmark --controller zero --robots 8 --seconds 2 --terrains gap,hurdle
                   --json ${CMOE_TEST_TMP_DIR}/benchmark.json)
  # the shipped policy (models/) still loads and runs: the demo's first step
  add_test(NAME tool_cmoe_benchmark_shipped_model
           COMMAND cmoe_benchmark ${PROJECT_SOURCE_DIR}/models/cmoe_small_harness.cmoe --robots 2 --seconds 1
                   --terrains flat,gap)
  set_tests_properties(tool_cmoe_benchmark_shipped_model PROPERTIES PASS_REGULAR_EXPRESSION "cmoe_small_harness.cmoe in the kinematic harness.*\ngap ")
  # the demo's policy walks: of 50 flat runways (20 s at 0.8 m/s, observation noise on, one
  # thread) it passes some (models/README.md: 34 of 100); the PPO-trained one passes none
  add_test(NAME tool_cmoe_benchmark_dagger_model_walks
           COMMAND cmoe_benchmark ${PROJECT_SOURCE_DIR}/models/cmoe_dagger_harness.cmoe --robots 50 --terrains flat
                   --threads 1)
  set_tests_properties(tool_cmoe_benchmark_dagger_model_walks PROPERTIES
                       PASS_REGULAR_EXPRESSION "cmoe_dagger_harness.cmoe in the kinematic harness.*\nflat +(1\\.|0\\.[1-9]|0\\.0[1-9]|0\\.00[1-9])")
  # the reactive gait's terrain pieces by name (0 or 1; 2 is refused)
  add_test(NAME tool_cmoe_benchmark_reactive_aware
           COMMAND cmoe_benchmark --controller reactive --gait reactive_aware=1 --robots 2 --seconds 1 --terrains stairs_up)
  set_tests_properties(tool_cmoe_benchmark_reactive_aware PROPERTIES PASS_REGULAR_EXPRESSION "gait reactive_aware=1.*
stairs_up ")
  add_test(NAME tool_cmoe_benchmark_reactive_aware_bad
           COMMAND cmoe_benchmark --controller reactive --gait reactive_aware=2 --robots 2 --seconds 1 --terrains flat)
  set_tests_properties(tool_cmoe_benchmark_reactive_aware_bad PROPERTIES WILL_FAIL TRUE)
  # a gait parameter by name reaches the scripted controller (and is named in the header)
  add_test(NAME tool_cmoe_benchmark_gait_override
           COMMAND cmoe_benchmark --controller aware --gait clearance=0.09 --robots 2 --seconds 1 --terrains flat)
  set_tests_properties(tool_cmoe_benchmark_gait_override PROPERTIES PASS_REGULAR_EXPRESSION "gait clearance=0.09")
  add_test(NAME tool_cmoe_benchmark_bad_gait_parameter
           COMMAND cmoe_benchmark --controller aware --gait clearence=0.09)
  set_tests_properties(tool_cmoe_benchmark_bad_gait_parameter PROPERTIES WILL_FAIL TRUE)
  add_test(NAME tool_cmoe_benchmark_gait_needs_scripted
           COMMAND cmoe_benchmark --controller zero --gait clearance=0.09)
  set_tests_properties(tool_cmoe_benchmark_gait_needs_scripted PROPERTIES WILL_FAIL TRUE)
  # the reactive gait as a controller, with a gait parameter
  add_test(NAME tool_cmoe_benchmark_reactive
           COMMAND cmoe_benchmark --controller reactive --gait step_length=0.18 --robots 2 --seconds 1 --terrains flat)
  set_tests_properties(tool_cmoe_benchmark_reactive PROPERTIES PASS_REGULAR_EXPRESSION
                       "reactive flat-ground gait in the kinematic harness[^\n]*gait step_length=0.18[^\n]*\n[^\n]*\nflat ")
  # the reactive gait's labels as actions (the imitation chains' expert), with a gait parameter;
  # the harness only
  add_test(NAME tool_cmoe_benchmark_expert
           COMMAND cmoe_benchmark --controller expert --gait reactive_aware=1 --robots 2 --seconds 1 --terrains stairs_up)
  set_tests_properties(tool_cmoe_benchmark_expert PROPERTIES PASS_REGULAR_EXPRESSION
                       "reactive gait's labels as actions in the kinematic harness[^\n]*gait reactive_aware=1[^\n]*\n[^\n]*\nstairs_up ")
  # its label options (cmoe_reward_probe's flags), in the heading and the JSON; only for it
  add_test(NAME tool_cmoe_benchmark_expert_labels
           COMMAND cmoe_benchmark --controller expert --expert-label targets --expert-label-bandwidth 40 --expert-smoothing 0.2
                   --robots 2 --seconds 1 --terrains flat --json ${CMOE_TEST_TMP_DIR}/benchmark_expert_labels.json)
  set_tests_properties(tool_cmoe_benchmark_expert_labels PROPERTIES FIXTURES_SETUP expert_labels_json PASS_REGULAR_EXPRESSION
                       "labels as actions in the kinematic harness[^\n]*, labels targets \\(bandwidth 40 rad/s\\), smoothing 0.2 ")
  add_test(NAME tool_cmoe_benchmark_expert_labels_json
           COMMAND ${CMAKE_COMMAND} -E cat ${CMOE_TEST_TMP_DIR}/benchmark_expert_labels.json)
  set_tests_properties(tool_cmoe_benchmark_expert_labels_json PROPERTIES FIXTURES_REQUIRED expert_labels_json
                       PASS_REGULAR_EXPRESSION "\"expert_labels\": {[^}]*\"label\": \"targets\"")
  # the shooting labels, worked out after the task's action delay
  add_test(NAME tool_cmoe_benchmark_expert_shooting
           COMMAND cmoe_benchmark --controller expert --expert-label shooting --expert-label-delay 1
                   --robots 2 --seconds 1 --terrains flat)
  set_tests_properties(tool_cmoe_benchmark_expert_shooting PROPERTIES PASS_REGULAR_EXPRESSION
                       "labels as actions in the kinematic harness[^\n]*, labels shooting, after the delay \\(")
  add_test(NAME tool_cmoe_benchmark_expert_label_delay_bad
           COMMAND cmoe_benchmark --controller expert --expert-label-delay 2 --robots 2 --seconds 1 --terrains flat)
  set_tests_properties(tool_cmoe_benchmark_expert_label_delay_bad PROPERTIES WILL_FAIL TRUE)
  add_test(NAME tool_cmoe_benchmark_expert_label_bad
           COMMAND cmoe_benchmark --controller expert --expert-label pd --robots 2 --seconds 1 --terrains flat)
  set_tests_properties(tool_cmoe_benchmark_expert_label_bad PROPERTIES WILL_FAIL TRUE)
  add_test(NAME tool_cmoe_benchmark_label_needs_expert
           COMMAND cmoe_benchmark --controller reactive --expert-smoothing 0.2 --robots 2 --seconds 1 --terrains flat)
  set_tests_properties(tool_cmoe_benchmark_label_needs_expert PROPERTIES WILL_FAIL TRUE)
  add_test(NAME tool_cmoe_benchmark_action_delay
           COMMAND cmoe_benchmark --controller zero --action-delay 0 --robots 2 --seconds 1 --terrains flat)
  set_tests_properties(tool_cmoe_benchmark_action_delay PROPERTIES PASS_REGULAR_EXPRESSION "action delay 0-0 physics steps")
  add_test(NAME tool_cmoe_benchmark_action_delay_bad
           COMMAND cmoe_benchmark --controller zero --action-delay 1.5 --robots 2 --seconds 1 --terrains flat)
  set_tests_properties(tool_cmoe_benchmark_action_delay_bad PROPERTIES WILL_FAIL TRUE)
  add_test(NAME tool_cmoe_benchmark_expert_harness_only
           COMMAND cmoe_benchmark --controller expert --sim mujoco --robots 2 --seconds 1 --terrains flat)
  set_tests_properties(tool_cmoe_benchmark_expert_harness_only PROPERTIES WILL_FAIL TRUE)
  add_test(NAME tool_cmoe_benchmark_bad_terrain
           COMMAND cmoe_benchmark --controller zero --terrains lava)
  set_tests_properties(tool_cmoe_benchmark_bad_terrain PROPERTIES WILL_FAIL TRUE)
  # a model's robots handed over to the expert's labels (with the expert's gait option), in the
  # heading and the JSON, or to the gait itself (which takes no label options); a gait as the
  # first controller, negative seconds and MuJoCo are refused
  add_test(NAME tool_cmoe_benchmark_handover
           COMMAND cmoe_benchmark ${PROJECT_SOURCE_DIR}/models/cmoe_small_harness.cmoe --handover-to-expert 0.5
                   --gait reactive_aware=1 --robots 2 --seconds 1 --terrains flat --json ${CMOE_TEST_TMP_DIR}/benchmark_handover.json)
  set_tests_properties(tool_cmoe_benchmark_handover PROPERTIES FIXTURES_SETUP handover_json PASS_REGULAR_EXPRESSION
                       "cmoe_small_harness.cmoe, then the reactive gait's labels from 0.5 s in the kinematic harness[^\n]*gait reactive_aware=1, labels torque .*# handed over at 0.5 s[^\n]*\n#[^\n]*tilted[^\n]*\nflat +[0-9]+ up, +[0-9]+ fell, +[0-9]+ passed; tilted +[0-9]+, of them fell +[0-9]+")
  add_test(NAME tool_cmoe_benchmark_handover_json
           COMMAND ${CMAKE_COMMAND} -E cat ${CMOE_TEST_TMP_DIR}/benchmark_handover.json)
  set_tests_properties(tool_cmoe_benchmark_handover_json PROPERTIES FIXTURES_REQUIRED handover_json
                       PASS_REGULAR_EXPRESSION "\"handover_seconds\": 0.5.*\"handover_tilt\": \\[")
  add_test(NAME tool_cmoe_benchmark_handover_gait
           COMMAND cmoe_benchmark ${PROJECT_SOURCE_DIR}/models/cmoe_small_harness.cmoe --handover-to-gait 0.5
                   --gait reactive_aware=1 --robots 2 --seconds 1 --terrains flat)
  set_tests_properties(tool_cmoe_benchmark_handover_gait PROPERTIES PASS_REGULAR_EXPRESSION
                       "cmoe_small_harness.cmoe, then the reactive gait from 0.5 s in the kinematic harness[^\n]*gait reactive_aware=1 \\(")
  add_test(NAME tool_cmoe_benchmark_handover_gait_no_labels
           COMMAND cmoe_benchmark ${PROJECT_SOURCE_DIR}/models/cmoe_small_harness.cmoe --handover-to-gait 0.5
                   --expert-label shooting --robots 2 --seconds 1 --terrains flat)
  set_tests_properties(tool_cmoe_benchmark_handover_gait_no_labels PROPERTIES WILL_FAIL TRUE)
  add_test(NAME tool_cmoe_benchmark_handover_needs_model
           COMMAND cmoe_benchmark --controller reactive --handover-to-expert 1 --robots 2 --seconds 1 --terrains flat)
  set_tests_properties(tool_cmoe_benchmark_handover_needs_model PROPERTIES WILL_FAIL TRUE)
  add_test(NAME tool_cmoe_benchmark_handover_bad
           COMMAND cmoe_benchmark ${PROJECT_SOURCE_DIR}/models/cmoe_small_harness.cmoe --handover-to-expert -1
                   --robots 2 --seconds 1 --terrains flat)
  set_tests_properties(tool_cmoe_benchmark_handover_bad PROPERTIES WILL_FAIL TRUE)
  add_test(NAME tool_cmoe_benchmark_handover_harness_only
           COMMAND cmoe_benchmark ${PROJECT_SOURCE_DIR}/models/cmoe_small_harness.cmoe --handover-to-expert 1 --sim mujoco
                   --robots 2 --seconds 1 --terrains flat)
  set_tests_properties(tool_cmoe_benchmark_handover_harness_only PROPERTIES WILL_FAIL TRUE)
  add_test(NAME tool_cmoe_benchmark_bad_model
           COMMAND cmoe_benchmark ${CMOE_TEST_TMP_DIR}/no_such_model.json)
  set_tests_properties(tool_cmoe_benchmark_bad_model PROPERTIES WILL_FAIL TRUE)
  if(CMOE_HAS_MUJOCO)
    add_test(NAME tool_cmoe_benchmark_mujoco
             COMMAND cmoe_benchmark --controller zero --sim both --robots 4 --seconds 2 --terrains flat,gap
                     --json ${CMOE_TEST_TMP_DIR}/benchmark_mujoco.json)
    add_test(NAME tool_cmoe_benchmark_mujoco_scripted
             COMMAND cmoe_benchmark --controller aware --sim both --robots 2 --seconds 2 --terrains flat)
    set_tests_properties(tool_cmoe_benchmark_mujoco_scripted PROPERTIES PASS_REGULAR_EXPRESSION "robot by robot, harness against MuJoCo")
    add_test(NAME tool_cmoe_benchmark_bad_sim COMMAND cmoe_benchmark --controller zero --sim bullet)
    set_tests_properties(tool_cmoe_benchmark_bad_sim PROPERTIES WILL_FAIL TRUE)
  endif()
endif()

# ---- the reward probe: every controller's reward per step and by term ----
if(TARGET cmoe_reward_probe)
  add_test(NAME tool_cmoe_reward_probe COMMAND cmoe_reward_probe --episodes 2 --steps 20 --terrain slope --difficulty 0.3)
  set_tests_properties(tool_cmoe_reward_probe PROPERTIES PASS_REGULAR_EXPRESSION "aware_pd .*expert_noise .*tracking_lin_vel")
  add_test(NAME tool_cmoe_reward_probe_no_disturbances
           COMMAND cmoe_reward_probe --episodes 1 --steps 5 --disturbances off)
  set_tests_properties(tool_cmoe_reward_probe_no_disturbances PROPERTIES PASS_REGULAR_EXPRESSION "no disturbances\n.*expert_noise")
  add_test(NAME tool_cmoe_reward_probe_continue
           COMMAND cmoe_reward_probe --episodes 1 --steps 5 --disturbances off --expert-replan continue)
  set_tests_properties(tool_cmoe_reward_probe_continue PROPERTIES PASS_REGULAR_EXPRESSION "times in 1 episodes, [^\n]*: continue;")
  add_test(NAME tool_cmoe_reward_probe_reactive
           COMMAND cmoe_reward_probe --episodes 1 --steps 5 --disturbances off --expert-kind reactive)
  set_tests_properties(tool_cmoe_reward_probe_reactive PROPERTIES PASS_REGULAR_EXPRESSION "expert_noise .*\n\\(the reactive expert, torque labels, took up")
  add_test(NAME tool_cmoe_reward_probe_bad_kind COMMAND cmoe_reward_probe --episodes 1 --steps 5 --expert-kind clocked)
  # targets labels (GaitExpertConfig::label), named in the summary; a bad label or bandwidth refused
  add_test(NAME tool_cmoe_reward_probe_targets
           COMMAND cmoe_reward_probe --episodes 1 --steps 5 --disturbances off --expert-label targets --expert-label-bandwidth 20)
  set_tests_properties(tool_cmoe_reward_probe_targets PROPERTIES PASS_REGULAR_EXPRESSION "expert_noise .*\n\\(the scripted expert, targets labels, took up")
  # the falls per row, and the episodes from the default pose
  add_test(NAME tool_cmoe_reward_probe_start_pose
           COMMAND cmoe_reward_probe --episodes 2 --steps 10 --disturbances off --start-pose nominal)
  set_tests_properties(tool_cmoe_reward_probe_start_pose PROPERTIES
                       PASS_REGULAR_EXPRESSION "falls: body contact/tilt/gap\nzero +[0-9.]+ [^\n]* m/s +[0-2]/[0-2]/[0-2]\n")
  add_test(NAME tool_cmoe_reward_probe_bad_start_pose COMMAND cmoe_reward_probe --episodes 1 --steps 5 --start-pose crouched)
  add_test(NAME tool_cmoe_reward_probe_bad_label COMMAND cmoe_reward_probe --episodes 1 --steps 5 --expert-label pd)
  add_test(NAME tool_cmoe_reward_probe_noise_correlation
           COMMAND cmoe_reward_probe --episodes 2 --steps 10 --disturbances off --expert-kind reactive --std 0.2 --noise-correlation 0.8)
  set_tests_properties(tool_cmoe_reward_probe_noise_correlation PROPERTIES PASS_REGULAR_EXPRESSION "expert_noise .*noise std 0.200, correlation 0.80\\)")
  add_test(NAME tool_cmoe_reward_probe_bad_noise_correlation COMMAND cmoe_reward_probe --episodes 1 --steps 5 --noise-correlation 1)
  add_test(NAME tool_cmoe_reward_probe_bad_label_bandwidth COMMAND cmoe_reward_probe --episodes 1 --steps 5 --expert-label targets --expert-label-bandwidth 500)
  set_tests_properties(tool_cmoe_reward_probe_bad_kind tool_cmoe_reward_probe_bad_label tool_cmoe_reward_probe_bad_label_bandwidth
                       tool_cmoe_reward_probe_bad_start_pose tool_cmoe_reward_probe_bad_noise_correlation PROPERTIES WILL_FAIL TRUE)
  add_test(NAME tool_cmoe_reward_probe_smoothing
           COMMAND cmoe_reward_probe --episodes 1 --steps 5 --disturbances off --expert-smoothing 0.3 --expert-gait tracking_bandwidth=25)
  set_tests_properties(tool_cmoe_reward_probe_smoothing PROPERTIES PASS_REGULAR_EXPRESSION "label smoothing 0.30, tracking bandwidth 25.0 rad/s")
  # the labels' dump and how much of them an MLP fits (tools/fit_labels.py)
  add_test(NAME tool_cmoe_reward_probe_dump
           COMMAND cmoe_reward_probe --episodes 3 --steps 30 --disturbances off --dump-labels ${CMOE_TEST_TMP_DIR}/labels.bin)
  set_tests_properties(tool_cmoe_reward_probe_dump PROPERTIES FIXTURES_SETUP labels_dump)
  # --dump-noisy: the states of the labels with noise on them (not the expert row's states)
  add_test(NAME tool_cmoe_reward_probe_dump_noisy
           COMMAND cmoe_reward_probe --episodes 3 --steps 30 --disturbances off --std 0.3 --dump-noisy
                   --dump-labels ${CMOE_TEST_TMP_DIR}/labels_noisy.bin)
  set_tests_properties(tool_cmoe_reward_probe_dump_noisy PROPERTIES FIXTURES_SETUP labels_noisy_dump)
  add_test(NAME tool_cmoe_reward_probe_dump_noisy_differs
           COMMAND ${CMAKE_COMMAND} -E compare_files ${CMOE_TEST_TMP_DIR}/labels.bin ${CMOE_TEST_TMP_DIR}/labels_noisy.bin)
  set_tests_properties(tool_cmoe_reward_probe_dump_noisy_differs PROPERTIES FIXTURES_REQUIRED "labels_dump;labels_noisy_dump"
                       WILL_FAIL TRUE)
  # --dump-hidden: the harness's state the observation does not carry, after the observation
  add_test(NAME tool_cmoe_reward_probe_dump_hidden
           COMMAND cmoe_reward_probe --episodes 3 --steps 30 --disturbances off --obs-noise off --dump-hidden
                   --dump-labels ${CMOE_TEST_TMP_DIR}/labels_hidden.bin)
  set_tests_properties(tool_cmoe_reward_probe_dump_hidden PROPERTIES FIXTURES_SETUP labels_hidden_dump
                       PASS_REGULAR_EXPRESSION "no disturbances, no observation noise")
  add_test(NAME tool_cmoe_reward_probe_hidden_needs_dump COMMAND cmoe_reward_probe --episodes 1 --steps 5 --dump-hidden)
  add_test(NAME tool_cmoe_reward_probe_bad_obs_noise COMMAND cmoe_reward_probe --episodes 1 --steps 5 --obs-noise maybe)
  set_tests_properties(tool_cmoe_reward_probe_hidden_needs_dump tool_cmoe_reward_probe_bad_obs_noise PROPERTIES WILL_FAIL TRUE)
  # the policy row: with --policy-mix 1 it executes the labels, so it visits the expert row's
  # states and dumps the same records, byte for byte; with 0 the model drives
  set(_probe_policy ${PROJECT_SOURCE_DIR}/models/cmoe_small_harness.cmoe)
  add_test(NAME tool_cmoe_reward_probe_policy_mix1
           COMMAND cmoe_reward_probe --episodes 3 --steps 30 --disturbances off --policy ${_probe_policy} --policy-mix 1
                   --dump-labels ${CMOE_TEST_TMP_DIR}/labels_policy_mix1.bin)
  set_tests_properties(tool_cmoe_reward_probe_policy_mix1 PROPERTIES FIXTURES_SETUP labels_policy_dump
                       PASS_REGULAR_EXPRESSION "\npolicy +[0-9.]+ .*\\(policy [^\n]*mixed with the labels by 1.00: mse\\(mean, label\\) [0-9.]+ per step")
  add_test(NAME tool_cmoe_reward_probe_policy_same_states
           COMMAND ${CMAKE_COMMAND} -E compare_files ${CMOE_TEST_TMP_DIR}/labels.bin ${CMOE_TEST_TMP_DIR}/labels_policy_mix1.bin)
  set_tests_properties(tool_cmoe_reward_probe_policy_same_states PROPERTIES FIXTURES_REQUIRED "labels_dump;labels_policy_dump")
  add_test(NAME tool_cmoe_reward_probe_policy_drives
           COMMAND cmoe_reward_probe --episodes 2 --steps 20 --disturbances off --policy ${_probe_policy})
  set_tests_properties(tool_cmoe_reward_probe_policy_drives PROPERTIES
                       PASS_REGULAR_EXPRESSION "mixed with the labels by 0.00: mse\\(mean, label\\) [0-9.]+ per step")
  add_test(NAME tool_cmoe_reward_probe_bad_policy_mix COMMAND cmoe_reward_probe --policy ${_probe_policy} --policy-mix 1.5)
  add_test(NAME tool_cmoe_reward_probe_bad_policy COMMAND cmoe_reward_probe --policy ${CMAKE_CURRENT_LIST_FILE})
  set_tests_properties(tool_cmoe_reward_probe_bad_policy_mix tool_cmoe_reward_probe_bad_policy PROPERTIES WILL_FAIL TRUE)
  find_program(CMOE_SYSTEM_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
  if(CMOE_SYSTEM_PYTHON AND CMOE_EXTERNAL_TESTS)
    add_test(NAME tool_fit_labels
             COMMAND ${CMOE_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}/tools/fit_labels.py ${CMOE_TEST_TMP_DIR}/labels.bin --epochs 1)
    set_tests_properties(tool_fit_labels PROPERTIES FIXTURES_REQUIRED labels_dump SKIP_RETURN_CODE 77
                         PASS_REGULAR_EXPRESSION "[0-9]+ steps of 3 episodes.*white part.*the newest frame.*held out.*the whole observation \\(527\\)")
    add_test(NAME tool_fit_labels_hidden
             COMMAND ${CMOE_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}/tools/fit_labels.py ${CMOE_TEST_TMP_DIR}/labels_hidden.bin
                     --epochs 1 --inputs full,hidden)
    set_tests_properties(tool_fit_labels_hidden PROPERTIES FIXTURES_REQUIRED labels_hidden_dump SKIP_RETURN_CODE 77
                         PASS_REGULAR_EXPRESSION "the whole observation \\(527\\).*the whole observation and the hidden state \\(551\\)")
    # the base velocity's three columns alone; the held-out episode (the last of 3), of at most
    # 30 records, counts as a fall with --steps 31, and its last 3 records are reported apart
    add_test(NAME tool_fit_labels_hidden_columns
             COMMAND ${CMOE_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}/tools/fit_labels.py ${CMOE_TEST_TMP_DIR}/labels_hidden.bin
                     --epochs 1 --inputs hidden --hidden-columns 10-12 --before-fall 3 --steps 31)
    set_tests_properties(tool_fit_labels_hidden_columns PROPERTIES FIXTURES_REQUIRED labels_hidden_dump SKIP_RETURN_CODE 77
                         PASS_REGULAR_EXPRESSION "hidden state \\(530\\).*the last 3 records before a fall \\(0\\.[0-9]+ of them\\): [0-9.]+; the rest: [0-9.]+")
    # all three episodes (at most 30 records) count as falls with --steps 31; then the ankles'
    # share at their limit
    add_test(NAME tool_fit_labels_falls
             COMMAND ${CMOE_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}/tools/fit_labels.py ${CMOE_TEST_TMP_DIR}/labels_hidden.bin
                     --falls --steps 31)
    set_tests_properties(tool_fit_labels_falls PROPERTIES FIXTURES_REQUIRED labels_hidden_dump SKIP_RETURN_CODE 77
                         PASS_REGULAR_EXPRESSION "3 of 3 episodes ended before 31 steps:\n +[0-9]+  (not tipped|tipped).*\nan ankle pitch within 0.03 rad of its lower limit: [0-9.]+ % of the falls' last 20 records, (nan|[0-9.]+) % of the other records")
    add_test(NAME tool_fit_labels_falls_needs_hidden
             COMMAND ${CMOE_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}/tools/fit_labels.py ${CMOE_TEST_TMP_DIR}/labels.bin --falls)
    set_tests_properties(tool_fit_labels_falls_needs_hidden PROPERTIES FIXTURES_REQUIRED labels_dump WILL_FAIL TRUE)
    add_test(NAME tool_fit_labels_bad_hidden_columns
             COMMAND ${CMOE_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}/tools/fit_labels.py ${CMOE_TEST_TMP_DIR}/labels_hidden.bin
                     --inputs hidden --hidden-columns 22-24)
    set_tests_properties(tool_fit_labels_bad_hidden_columns PROPERTIES FIXTURES_REQUIRED labels_hidden_dump WILL_FAIL TRUE)
    add_test(NAME tool_fit_labels_check COMMAND ${CMOE_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}/tools/fit_labels.py --check)
    set_tests_properties(tool_fit_labels_check PROPERTIES PASS_REGULAR_EXPRESSION ": ok")
    add_test(NAME tool_fit_labels_not_a_dump
             COMMAND ${CMOE_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}/tools/fit_labels.py ${CMAKE_CURRENT_LIST_FILE})
    set_tests_properties(tool_fit_labels_not_a_dump PROPERTIES WILL_FAIL TRUE)
    # the shipped model's policy fitted to the dumped labels (exit 0 only if the training mse
    # fell), then driven by the probe; the six episodes, of at most 30 records (fewer where one
    # fell), are all shorter than --steps 31 and count as falls, so --drop-before-fall 3
    # leaves 6 x 3 records out
    add_test(NAME tool_fit_policy
             COMMAND ${CMOE_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}/tools/fit_policy.py ${_probe_policy}
                     ${CMOE_TEST_TMP_DIR}/labels.bin,${CMOE_TEST_TMP_DIR}/labels_policy_mix1.bin ${CMOE_TEST_TMP_DIR}/fitted.cmoe --epochs 2
                     --drop-before-fall 3 --steps 31)
    set_tests_properties(tool_fit_policy PROPERTIES FIXTURES_REQUIRED "labels_dump;labels_policy_dump" FIXTURES_SETUP fitted_policy
                         SKIP_RETURN_CODE 77 PASS_REGULAR_EXPRESSION "samples of 6 episodes.*left out: 18 records, the last 3 of the episodes that ended in a fall before 31 steps.*start: training mse [0-9.]+.*epoch 2: training mse [0-9.]+.*wrote ")
    add_test(NAME tool_fit_policy_drives
             COMMAND cmoe_reward_probe --episodes 1 --steps 10 --disturbances off --policy ${CMOE_TEST_TMP_DIR}/fitted.cmoe)
    set_tests_properties(tool_fit_policy_drives PROPERTIES FIXTURES_REQUIRED fitted_policy
                         PASS_REGULAR_EXPRESSION "fitted.cmoe, mixed with the labels by 0.00")
    add_test(NAME tool_fit_policy_not_a_dump
             COMMAND ${CMOE_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}/tools/fit_policy.py ${_probe_policy} ${CMAKE_CURRENT_LIST_FILE} ${CMOE_TEST_TMP_DIR}/never.cmoe)
    add_test(NAME tool_fit_policy_not_a_model
             COMMAND ${CMOE_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}/tools/fit_policy.py ${CMAKE_CURRENT_LIST_FILE} ${CMOE_TEST_TMP_DIR}/labels.bin ${CMOE_TEST_TMP_DIR}/never.cmoe)
    set_tests_properties(tool_fit_policy_not_a_model PROPERTIES FIXTURES_REQUIRED labels_dump)
    add_test(NAME tool_fit_policy_bad_drop
             COMMAND ${CMOE_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}/tools/fit_policy.py ${_probe_policy} ${CMOE_TEST_TMP_DIR}/labels.bin ${CMOE_TEST_TMP_DIR}/never.cmoe --drop-before-fall -1)
    set_tests_properties(tool_fit_policy_not_a_dump tool_fit_policy_not_a_model tool_fit_policy_bad_drop PROPERTIES WILL_FAIL TRUE)
  endif()
  add_test(NAME tool_cmoe_reward_probe_bad_smoothing COMMAND cmoe_reward_probe --expert-smoothing 1)
  add_test(NAME tool_cmoe_reward_probe_bad_gait COMMAND cmoe_reward_probe --expert-gait tracking_bandwith=25)
  add_test(NAME tool_cmoe_reward_probe_bad_terrain COMMAND cmoe_reward_probe --terrain lava)
  add_test(NAME tool_cmoe_reward_probe_bad_disturbances COMMAND cmoe_reward_probe --disturbances maybe)
  add_test(NAME tool_cmoe_reward_probe_bad_replan COMMAND cmoe_reward_probe --expert-replan later)
  set_tests_properties(tool_cmoe_reward_probe_bad_terrain tool_cmoe_reward_probe_bad_disturbances
                       tool_cmoe_reward_probe_bad_replan tool_cmoe_reward_probe_bad_smoothing tool_cmoe_reward_probe_bad_gait
                       PROPERTIES WILL_FAIL TRUE)
endif()

# ---- the analysis tool: an untrained mixture's gates recorded, the metrics, the plots ----
if(TARGET cmoe_analyze)
  add_test(NAME tool_cmoe_analyze
           COMMAND cmoe_analyze --untrained cmoe --robots 4 --seconds 1 --every 2 --terrains flat,gap
                   --out ${CMOE_TEST_TMP_DIR}/analysis)
  set_tests_properties(tool_cmoe_analyze PROPERTIES FIXTURES_SETUP analysis_out
                       PASS_REGULAR_EXPRESSION "silhouette .*NMI .*expert ablation")
  add_test(NAME tool_cmoe_analyze_bad_variant COMMAND cmoe_analyze --untrained huge_moe)
  set_tests_properties(tool_cmoe_analyze_bad_variant PROPERTIES WILL_FAIL TRUE)
  add_test(NAME tool_cmoe_analyze_bad_model COMMAND cmoe_analyze ${CMOE_TEST_TMP_DIR}/no_such_model.json)
  set_tests_properties(tool_cmoe_analyze_bad_model PROPERTIES WILL_FAIL TRUE)
  # the shipped DAgger policies' gates (models/README.md): fitted with CMoE's contrastive loss
  # they tell flat ground from the slope (NMI 0.33 on this run), without it they do not (0.02)
  foreach(_m cmoe_dagger_contrastive_harness cmoe_dagger_harness)
    add_test(NAME tool_cmoe_analyze_gates_${_m}
             COMMAND cmoe_analyze ${PROJECT_SOURCE_DIR}/models/${_m}.cmoe --robots 10 --seconds 5 --terrains flat,slope
                     --no-course --no-ablation --threads 1 --out ${CMOE_TEST_TMP_DIR}/gates_${_m})
  endforeach()
  set_tests_properties(tool_cmoe_analyze_gates_cmoe_dagger_contrastive_harness PROPERTIES
                       PASS_REGULAR_EXPRESSION "NMI 0\\.([2-9]|1[5-9])")
  set_tests_properties(tool_cmoe_analyze_gates_cmoe_dagger_harness PROPERTIES PASS_REGULAR_EXPRESSION "NMI 0\\.0[0-9]")
  find_program(CMOE_PLOT_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
  if(CMOE_PLOT_PYTHON AND CMOE_EXTERNAL_TESTS)
    add_test(NAME tool_plot_analysis
             COMMAND ${CMOE_PLOT_PYTHON} ${PROJECT_SOURCE_DIR}/tools/plot_analysis.py ${CMOE_TEST_TMP_DIR}/analysis
                     --tsne-samples 200)
    # 77: matplotlib or scikit-learn is not importable, the test is skipped
    set_tests_properties(tool_plot_analysis PROPERTIES FIXTURES_REQUIRED analysis_out SKIP_RETURN_CODE 77
                         PASS_REGULAR_EXPRESSION "course_activation.png.*gates_tsne.png.*ablation.png")
  endif()
endif()

# ---- the training tool: a short run, its resume, the same run twice gives the same model ----
if(TARGET cmoe_train)
  set(_train ${CMOE_TEST_TMP_DIR}/train)
  set(_train_args --iterations 2 --envs 8 --steps 4 --checkpoint-every 1 --seed 3 --quiet)
  # a test that the metadata of a model a fixture trained matches REGEX (cmoe_inspect prints it)
  function(cmoe_train_metadata_test name model fixture regex)
    add_test(NAME ${name} COMMAND cmoe_inspect ${model})
    set_tests_properties(${name} PROPERTIES FIXTURES_REQUIRED ${fixture} PASS_REGULAR_EXPRESSION "${regex}")
  endfunction()
  add_test(NAME tool_cmoe_train COMMAND cmoe_train ${_train_args} --out ${_train}/a)
  add_test(NAME tool_cmoe_train_again COMMAND cmoe_train ${_train_args} --out ${_train}/b)
  set_tests_properties(tool_cmoe_train PROPERTIES FIXTURES_SETUP train_a)
  set_tests_properties(tool_cmoe_train_again PROPERTIES FIXTURES_SETUP train_b)
  add_test(NAME tool_cmoe_train_deterministic
           COMMAND ${CMAKE_COMMAND} -E compare_files ${_train}/a/model.cmoe ${_train}/b/model.cmoe)
  set_tests_properties(tool_cmoe_train_deterministic PROPERTIES FIXTURES_REQUIRED "train_a;train_b")
  add_test(NAME tool_cmoe_train_resume
           COMMAND cmoe_train --resume ${_train}/b/checkpoint.cmoe --iterations 3 --envs 8 --steps 4 --seed 3
                   --out ${_train}/b)
  set_tests_properties(tool_cmoe_train_resume PROPERTIES FIXTURES_REQUIRED "train_a;train_b;train_deterministic"
                       PASS_REGULAR_EXPRESSION "iterations 2\\.\\.3")
  set_tests_properties(tool_cmoe_train_deterministic PROPERTIES FIXTURES_SETUP train_deterministic)
  add_test(NAME tool_cmoe_train_resume_wrong_envs
           COMMAND cmoe_train --resume ${_train}/a/checkpoint.cmoe --iterations 3 --envs 9 --steps 4 --out ${_train}/c)
  set_tests_properties(tool_cmoe_train_resume_wrong_envs PROPERTIES FIXTURES_REQUIRED train_a WILL_FAIL TRUE)
  add_test(NAME tool_cmoe_train_bad_variant COMMAND cmoe_train --variant huge_moe --out ${_train}/d)
  set_tests_properties(tool_cmoe_train_bad_variant PROPERTIES WILL_FAIL TRUE)
  add_test(NAME tool_cmoe_train_bad_widths COMMAND cmoe_train --critic-hidden 64,0 --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_switch COMMAND cmoe_train --only-positive-rewards maybe --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_std COMMAND cmoe_train --init-std 0 --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_reward COMMAND cmoe_train --reward action_rat=-0.01 --out ${_train}/d)
  add_test(NAME tool_cmoe_train_share_without_imitation COMMAND cmoe_train --expert-share 0.5 --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_share COMMAND cmoe_train --imitation 1 --expert-share 2 --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_disturbances COMMAND cmoe_train --disturbances maybe --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_mix COMMAND cmoe_train --imitation 1 --expert-share 1 --expert-mix states --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_expert_iterations COMMAND cmoe_train --imitation 1 --expert-iterations 0 --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_replan COMMAND cmoe_train --imitation 1 --expert-replan resume --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_expert_kind COMMAND cmoe_train --imitation 1 --expert-kind clocked --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_start_pose COMMAND cmoe_train --start-pose crouched --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_expert_label COMMAND cmoe_train --imitation 1 --expert-label pd --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_label_bandwidth COMMAND cmoe_train --imitation 1 --expert-label targets --expert-label-bandwidth 500 --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_hold COMMAND cmoe_train --imitation 1 --imitation-iterations 5 --imitation-hold 5 --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_lift_wait COMMAND cmoe_train --imitation 1 --expert-lift-wait 0.5 --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_expert_observed COMMAND cmoe_train --imitation 1 --expert-observed expert --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_expert_gait_name COMMAND cmoe_train --imitation 1 --expert-gait clearence=0.09 --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_expert_gait_value COMMAND cmoe_train --imitation 1 --expert-gait clearance=0 --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_expert_smoothing COMMAND cmoe_train --imitation 1 --expert-smoothing 1 --out ${_train}/d)
  add_test(NAME tool_cmoe_train_replay_steps_without_buffer COMMAND cmoe_train --imitation 1 --imitation-replay-steps 2 --out ${_train}/d)
  add_test(NAME tool_cmoe_train_replay_without_imitation COMMAND cmoe_train --imitation-replay 64 --imitation-replay-steps 2 --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_replay COMMAND cmoe_train --imitation 1 --imitation-replay -1 --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_harness_name COMMAND cmoe_train --harness slip_tolerence=0.02 --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_harness_value COMMAND cmoe_train --harness slip_tolerance=1 --out ${_train}/d)
  set_tests_properties(tool_cmoe_train_bad_widths tool_cmoe_train_bad_switch tool_cmoe_train_bad_std
                       tool_cmoe_train_bad_reward tool_cmoe_train_share_without_imitation tool_cmoe_train_bad_share
                       tool_cmoe_train_bad_disturbances tool_cmoe_train_bad_mix tool_cmoe_train_bad_expert_iterations
                       tool_cmoe_train_bad_expert_gait_name tool_cmoe_train_bad_expert_gait_value tool_cmoe_train_bad_expert_observed
                       tool_cmoe_train_bad_expert_smoothing tool_cmoe_train_replay_steps_without_buffer
                       tool_cmoe_train_replay_without_imitation tool_cmoe_train_bad_replay
                       tool_cmoe_train_bad_replan tool_cmoe_train_bad_expert_kind tool_cmoe_train_bad_expert_label
                       tool_cmoe_train_bad_label_bandwidth tool_cmoe_train_bad_start_pose tool_cmoe_train_bad_hold tool_cmoe_train_bad_lift_wait
                       tool_cmoe_train_bad_harness_name tool_cmoe_train_bad_harness_value PROPERTIES WILL_FAIL TRUE)
  # a new run from a model file's networks: the std set, the first iteration a value warm-up
  # (the learning rate stays where it started: the 11th column; the std the 12th), both in the
  # metadata
  add_test(NAME tool_cmoe_train_init_model
           COMMAND cmoe_train --init-model ${_train}/a/model.cmoe --iterations 2 --envs 8 --steps 4 --critic-warmup 1
                   --set-std 0.3 --fixed-std --out ${_train}/h)
  set_tests_properties(tool_cmoe_train_init_model PROPERTIES FIXTURES_REQUIRED train_a FIXTURES_SETUP train_h)
  add_test(NAME tool_cmoe_train_init_model_log COMMAND ${CMAKE_COMMAND} -E cat ${_train}/h/log.csv)
  set_tests_properties(tool_cmoe_train_init_model_log PROPERTIES FIXTURES_REQUIRED train_h
                       PASS_REGULAR_EXPRESSION "\n1,[^,\n]*,[^,\n]*,[^,\n]*,[^,\n]*,[^,\n]*,[^,\n]*,[^,\n]*,[^,\n]*,[^,\n]*,0\\.001,0\\.3,")
  cmoe_train_metadata_test(tool_cmoe_train_init_model_warmup_metadata ${_train}/h/model.cmoe train_h
                           "\"critic_warmup\": *1(\\.0)?,")
  cmoe_train_metadata_test(tool_cmoe_train_init_model_std_metadata ${_train}/h/model.cmoe train_h "\"set_std\": *0\\.3")
  add_test(NAME tool_cmoe_train_set_std_without_model COMMAND cmoe_train --set-std 0.3 --out ${_train}/d)
  add_test(NAME tool_cmoe_train_resume_and_init_model
           COMMAND cmoe_train --resume ${_train}/a/checkpoint.cmoe --init-model ${_train}/a/model.cmoe --out ${_train}/d)
  add_test(NAME tool_cmoe_train_bad_critic_warmup COMMAND cmoe_train --critic-warmup 1.5 --out ${_train}/d)
  add_test(NAME tool_cmoe_train_missing_init_model COMMAND cmoe_train --init-model ${_train}/none.cmoe --out ${_train}/d)
  set_tests_properties(tool_cmoe_train_set_std_without_model tool_cmoe_train_resume_and_init_model
                       tool_cmoe_train_bad_critic_warmup tool_cmoe_train_missing_init_model PROPERTIES WILL_FAIL TRUE)
  set_tests_properties(tool_cmoe_train_resume_and_init_model PROPERTIES FIXTURES_REQUIRED train_a)
  # imitation of the scripted gait: the log's weight holds for --imitation-hold iterations, then
  # falls to 0 at --imitation-iterations (2, 2, then 1 half-way from 1 to 3; the expert mixed
  # into every action, its share on its own schedule, keeping its phase when it takes up a plan
  # again and waiting for the robot's foot, the learner observing its own actions; two harness
  # overrides: half the legs' disagreement left to the feet, which then slide only beyond 2 cm;
  # DAgger's replay of the aggregated samples, its loss in the log's last column)
  add_test(NAME tool_cmoe_train_imitation
           COMMAND cmoe_train --iterations 3 --envs 8 --steps 4 --imitation 2 --imitation-iterations 3 --imitation-hold 1
                   --expert-share 0.5 --expert-mix actions --expert-iterations 4 --expert-replan continue
                   --expert-lift-wait 0.2 --expert-observed policy --expert-smoothing 0.3 --imitation-replay 64 --imitation-replay-steps 2 --harness joint_compliance=0.5 --harness slip_tolerance=0.02 --init-std 0.05 --entropy-coef 0 --commands forward --disturbances off
                   --out ${_train}/f)
  # the reactive gait as the expert with targets labels, named in the run's metadata
  add_test(NAME tool_cmoe_train_reactive_expert
           COMMAND cmoe_train --iterations 1 --envs 4 --steps 4 --imitation 1 --expert-share 1 --expert-kind reactive
                   --expert-label targets --expert-label-bandwidth 20 --disturbances off --start-pose nominal --out ${_train}/g)
  set_tests_properties(tool_cmoe_train_reactive_expert PROPERTIES FIXTURES_SETUP train_g)
  cmoe_train_metadata_test(tool_cmoe_train_reactive_expert_metadata ${_train}/g/model.cmoe train_g
                           "\"expert_kind\": *\"reactive\",[^}]*\"expert_label\": *\"targets\",[^}]*\"expert_label_bandwidth\": *20")
  cmoe_train_metadata_test(tool_cmoe_train_start_pose_metadata ${_train}/g/model.cmoe train_g "\"start_pose\": *\"nominal\"")
  add_test(NAME tool_cmoe_train_imitation_log COMMAND ${CMAKE_COMMAND} -E cat ${_train}/f/log.csv)
  set_tests_properties(tool_cmoe_train_imitation PROPERTIES FIXTURES_SETUP train_f)
  set_tests_properties(tool_cmoe_train_imitation_log PROPERTIES FIXTURES_REQUIRED train_f
                       PASS_REGULAR_EXPRESSION "imitation_loss,replay_loss\n1,[^\n]*,2,[0-9.e+-]+,[0-9.e+-]*[1-9][0-9.e+-]*\n2,[^\n]*,2,[0-9.e+-]+,[0-9.e+-]*[1-9][0-9.e+-]*\n3,[^\n]*,1,[0-9.e+-]+,[0-9.e+-]*[1-9][0-9.e+-]*\n")
  add_test(NAME tool_cmoe_train_official
           COMMAND cmoe_train --size official --variant vanilla_moe --iterations 1 --envs 4 --steps 2
                   --reward action_rate=-0.01 --out ${_train}/e)
  set_tests_properties(tool_cmoe_train_official PROPERTIES PASS_REGULAR_EXPRESSION "vanilla_moe \\(official")
  if(TARGET cmoe_analyze)
    add_test(NAME tool_cmoe_analyze_trained
             COMMAND cmoe_analyze ${_train}/a/model.cmoe --robots 2 --seconds 0.5 --terrains gap --no-course --no-ablation
                     --out ${_train}/a/analysis)
    set_tests_properties(tool_cmoe_analyze_trained PROPERTIES FIXTURES_REQUIRED train_a PASS_REGULAR_EXPRESSION "silhouette")
  endif()
  # the whole comparison end to end at a toy budget: train, benchmark, analyse, summarise
  find_program(CMOE_BASH bash)
  if(TARGET cmoe_analyze AND CMOE_BASH AND CMOE_PLOT_PYTHON AND CMOE_EXTERNAL_TESTS)
    add_test(NAME tool_reproduce
             COMMAND ${CMOE_BASH} ${PROJECT_SOURCE_DIR}/tools/reproduce.sh --build ${PROJECT_BINARY_DIR}
                     --out ${_train}/reproduce --iterations 2 --envs 8 --seeds "1 2" --variants "base cmoe"
                     --robots 2 --seconds 1 --threads 1 -- --steps 4)
    set_tests_properties(tool_reproduce PROPERTIES PASS_REGULAR_EXPRESSION "\\| slope \\| .* \\| .* \\|.*summary.md")
  endif()
endif()

# the DAgger recipe of the shipped policy (tools/dagger.sh) end to end at a toy size: the
# clone and one round, each model written and benchmarked
find_program(CMOE_BASH bash)
if(TARGET cmoe_reward_probe AND TARGET cmoe_benchmark AND CMOE_BASH AND CMOE_SYSTEM_PYTHON AND CMOE_EXTERNAL_TESTS)
  add_test(NAME tool_dagger_toy
           COMMAND ${CMOE_BASH} -c "rm -rf \"$1\" && bash \"$0\" --toy --rounds 1 --build \"$2\" --out \"$1\""
                   ${PROJECT_SOURCE_DIR}/tools/dagger.sh ${CMOE_TEST_TMP_DIR}/dagger ${PROJECT_BINARY_DIR})
  set_tests_properties(tool_dagger_toy PROPERTIES SKIP_RETURN_CODE 77
                       PASS_REGULAR_EXPRESSION "epoch 1: training mse.*\nslope .*epoch 1: training mse.*\nslope .*dagger.sh: [^\n]*/md1.cmoe\n")
  # and its rough recipe: the expert's climbs in the clone's data, the rounds' dumps up stairs
  # and on mix2, every model benchmarked there too
  add_test(NAME tool_dagger_toy_rough
           COMMAND ${CMOE_BASH} -c "rm -rf \"$1\" && bash \"$0\" --toy --recipe rough --rounds 1 --build \"$2\" --out \"$1\" && ls \"$1\""
                   ${PROJECT_SOURCE_DIR}/tools/dagger.sh ${CMOE_TEST_TMP_DIR}/dagger_rough ${PROJECT_BINARY_DIR})
  set_tests_properties(tool_dagger_toy_rough PROPERTIES SKIP_RETURN_CODE 77
                       PASS_REGULAR_EXPRESSION "epoch 1: training mse.*\nslope .*\nstairs_up .*\nmix2 .*epoch 1: training mse.*\nmix2 .*dagger.sh: [^\n]*/md1.cmoe\n.*dg1_stairs_up.bin.*en1_stairs_up.bin.*md1.cmoe.rough.bench")
endif()
# a model of another variant made by tools/derive_variant.py runs in the C++ benchmark
if(TARGET cmoe_benchmark AND CMOE_BASH AND CMOE_SYSTEM_PYTHON AND CMOE_EXTERNAL_TESTS)
  foreach(_variant vanilla_moe base)
    add_test(NAME tool_derive_variant_${_variant}
             COMMAND ${CMOE_BASH} -c "\"$0\" \"$1\" \"$2\" \"$3\" --variant $4 || exit $?; \"$5\" \"$3\" --robots 2 --seconds 0.5 --terrains flat --threads 1"
                     ${CMOE_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}/tools/derive_variant.py
                     ${PROJECT_SOURCE_DIR}/models/cmoe_small_harness.cmoe ${CMOE_TEST_TMP_DIR}/derived_${_variant}.cmoe
                     ${_variant} $<TARGET_FILE:cmoe_benchmark>)
    set_tests_properties(tool_derive_variant_${_variant} PROPERTIES SKIP_RETURN_CODE 77
                         PASS_REGULAR_EXPRESSION "\\(${_variant}\\).*\nflat +0\\.")
  endforeach()
endif()
# --expert-gait reaches every dump's probe command (the clone's and rounds 1-5's six)
if(CMOE_BASH)
  set(_gait "--expert-gait swing_floor=0.02 --expert-gait speed=0.6 ")
  string(REPEAT "(.*\n)?[^\n]*probe [^\n]*${_gait}[^\n]*o/dg[1-5][fs]?.bin\n" 6 _rounds)  # (no {6} in CMake's regex)
  add_test(NAME tool_dagger_print_expert_gait
           COMMAND ${CMOE_BASH} ${PROJECT_SOURCE_DIR}/tools/dagger.sh --print --rounds 5 --out o
                   --expert-gait swing_floor=0.02 --expert-gait speed=0.6)
  set_tests_properties(tool_dagger_print_expert_gait PROPERTIES
                       PASS_REGULAR_EXPRESSION "probe [^\n]*${_gait}[^\n]*o/en1.bin\n${_rounds}")
  # --expert-label, --expert-label-bandwidth and --expert-label-delay reach every dump's probe
  # command (the clone's and round 1's)
  set(_labels "--expert-label targets --expert-label-bandwidth 40 --expert-label-delay 1 ")
  add_test(NAME tool_dagger_print_expert_label
           COMMAND ${CMOE_BASH} ${PROJECT_SOURCE_DIR}/tools/dagger.sh --print --rounds 1 --out o
                   --expert-label targets --expert-label-bandwidth 40 --expert-label-delay 1)
  set_tests_properties(tool_dagger_print_expert_label PROPERTIES
                       PASS_REGULAR_EXPRESSION "probe [^\n]*${_labels}[^\n]*o/en1.bin\n(.*\n)?[^\n]*probe [^\n]*${_labels}[^\n]*o/dg1.bin\n")
  # --contrastive reaches every fit (the clone's and rounds 1-2's)
  add_test(NAME tool_dagger_print_contrastive
           COMMAND ${CMOE_BASH} ${PROJECT_SOURCE_DIR}/tools/dagger.sh --print --rounds 2 --out o --contrastive 0.5)
  set_tests_properties(tool_dagger_print_contrastive PROPERTIES
                       PASS_REGULAR_EXPRESSION "fit_policy.py [^\n]* o/me.cmoe [^\n]*--contrastive 0.5\n(.*\n)?[^\n]*fit_policy.py [^\n]* o/md1.cmoe [^\n]*--contrastive 0.5\n(.*\n)?[^\n]*fit_policy.py [^\n]* o/md2.cmoe [^\n]*--contrastive 0.5\n")
endif()

# ---- the MuJoCo adapter: the contract checks, kinematics, heightfield, parity with the harness ----
if(CMOE_HAS_MUJOCO)
  add_executable(cmoe_tests_mujoco sim/mujoco_adapter.cpp)
  target_link_libraries(cmoe_tests_mujoco PRIVATE cmoe_test_main cmoe::cmoe cmoe_dev_options doctest::doctest mujoco::mujoco)
  doctest_discover_tests(cmoe_tests_mujoco)
endif()

# ---- Eigen's own allocation guard on the real-time paths ----
add_executable(cmoe_tests_no_malloc realtime/no_malloc.cpp)
target_link_libraries(cmoe_tests_no_malloc PRIVATE cmoe::cmoe cmoe_dev_options doctest::doctest)
target_compile_definitions(cmoe_tests_no_malloc PRIVATE EIGEN_RUNTIME_NO_MALLOC)
add_test(NAME no_malloc COMMAND cmoe_tests_no_malloc)

# ---- every public header compiles on its own ----
if(CMOE_HEADER_CHECK)
file(GLOB_RECURSE CMOE_PUBLIC_HEADERS RELATIVE ${PROJECT_SOURCE_DIR}/include
     CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/include/cmoe/*.hpp)
# the areas' umbrella headers only include headers checked on their own, and cmoe/cmoe.hpp
# includes them all: it stands for them (a clash between two areas still shows)
list(FILTER CMOE_PUBLIC_HEADERS EXCLUDE REGEX "^cmoe/(analysis|contrastive|core|deploy|estimators|io|moe|nn|policy|reward|rl|robot|sim|terrain)\\.hpp$")
# (the MuJoCo adapter needs MuJoCo's headers: checked only where MuJoCo is found)
if(NOT CMOE_HAS_MUJOCO)
  list(FILTER CMOE_PUBLIC_HEADERS EXCLUDE REGEX "cmoe/sim/mujoco_adapter\\.hpp$")
endif()
set(CMOE_HEADER_SOURCES "")
foreach(header IN LISTS CMOE_PUBLIC_HEADERS)
  string(MAKE_C_IDENTIFIER ${header} id)
  set(src ${CMAKE_CURRENT_BINARY_DIR}/headers/${id}.cpp)
  set(content "#include <${header}>\n#include <${header}>  // include guard\n")
  if(EXISTS ${src})
    file(READ ${src} old)
  else()
    set(old "")
  endif()
  if(NOT old STREQUAL content)
    file(WRITE ${src} "${content}")
  endif()
  list(APPEND CMOE_HEADER_SOURCES ${src})
endforeach()
# part of the default build: a header that misses an include fails the build itself
add_library(cmoe_header_check OBJECT ${CMOE_HEADER_SOURCES})
target_link_libraries(cmoe_header_check PRIVATE cmoe::cmoe cmoe_dev_options)
if(CMOE_HAS_MUJOCO)
  target_link_libraries(cmoe_header_check PRIVATE mujoco::mujoco)
endif()
# what is checked is that each header compiles, not its code: no optimisation
target_compile_options(cmoe_header_check PRIVATE -O0)
endif()

# ---- a consumer project builds against cmoe both ways ----
if(CMOE_EXTERNAL_TESTS)
foreach(mode find_package add_subdirectory)
  add_test(NAME consumer_${mode}
    COMMAND ${CMAKE_COMMAND}
      -DMODE=${mode}
      -DCMOE_SOURCE=${PROJECT_SOURCE_DIR}
      -DWORK=${CMAKE_CURRENT_BINARY_DIR}/consumer_${mode}
      -DCXX=${CMAKE_CXX_COMPILER}
      -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/run_consumer.cmake)
  set_tests_properties(consumer_${mode} PROPERTIES LABELS packaging)
endforeach()
endif()

# ---- the library builds and works with exceptions and RTTI off ----
add_executable(cmoe_tests_no_exceptions realtime/no_exceptions.cpp)
target_link_libraries(cmoe_tests_no_exceptions PRIVATE cmoe::cmoe cmoe_dev_options)
target_compile_options(cmoe_tests_no_exceptions PRIVATE -fno-exceptions -fno-rtti)
add_test(NAME no_exceptions COMMAND cmoe_tests_no_exceptions)

# ---- an embedded policy: cmoe_embed's header of a golden policy file, built without exceptions ----
if(TARGET cmoe_embed)
  set(CMOE_EMBEDDED_HEADER ${CMAKE_CURRENT_BINARY_DIR}/embedded/small_policy.hpp)
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/embedded)
  add_custom_command(OUTPUT ${CMOE_EMBEDDED_HEADER}
    COMMAND cmoe_embed ${CMAKE_CURRENT_SOURCE_DIR}/golden/exported_small_policy.json -o ${CMOE_EMBEDDED_HEADER}
            --namespace small_policy
    DEPENDS cmoe_embed ${CMAKE_CURRENT_SOURCE_DIR}/golden/exported_small_policy.json
    COMMENT "cmoe_embed: the golden policy as a header")
  add_executable(cmoe_tests_embedded deploy/embedded_header.cpp support/alloc_counter.cpp ${CMOE_EMBEDDED_HEADER})
  target_include_directories(cmoe_tests_embedded PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/embedded)
  target_link_libraries(cmoe_tests_embedded PRIVATE cmoe::cmoe cmoe_dev_options)
  target_compile_options(cmoe_tests_embedded PRIVATE -fno-exceptions -fno-rtti)
  target_compile_definitions(cmoe_tests_embedded PRIVATE CMOE_GOLDEN_DIR="${CMAKE_CURRENT_SOURCE_DIR}/golden")
  add_test(NAME embedded_policy COMMAND cmoe_tests_embedded)
  # the tool refuses what it cannot embed
  add_test(NAME tool_cmoe_embed_bad_model COMMAND cmoe_embed ${CMOE_TEST_TMP_DIR}/no_such_model.json -o ${CMOE_TEST_TMP_DIR}/x.hpp)
  set_tests_properties(tool_cmoe_embed_bad_model PROPERTIES WILL_FAIL TRUE)
endif()

# ---- the Python tools (exporter, twin, file codec, fixture reproducibility) ----
find_program(CMOE_SYSTEM_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(CMOE_SYSTEM_PYTHON AND CMOE_EXTERNAL_TESTS)
  add_test(NAME python_tools
           COMMAND ${CMOE_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}/tools/python/test_tools.py)
  # 77: torch is not importable, the test is skipped
  set_tests_properties(python_tools PROPERTIES SKIP_RETURN_CODE 77)
endif()
