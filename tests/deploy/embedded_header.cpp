// SPDX-License-Identifier: BSD-3-Clause
// Built with -fno-exceptions -fno-rtti against the header `cmoe_embed` writes from
// tests/golden/exported_small_policy.json (tests/CMakeLists.txt generates it at build time): the
// embedded policy gives the loaded model's actions bit for bit, reproduces the file's test
// vector, carries its spec, and allocates nothing.
#include "small_policy.hpp"

#include "cmoe/io/deploy_formats.hpp"
#include "../support/alloc_counter.hpp"

#include <cstdio>
#include <cstring>
#include <string>

#if defined(__cpp_exceptions) || defined(__EXCEPTIONS) || defined(__GXX_RTTI)
#error "this test must be compiled with -fno-exceptions -fno-rtti"
#endif

namespace {
small_policy::Policy embedded;  // static storage: no heap, no file system
}

int main() {
  int failures = 0;
  auto check = [&failures](bool ok, const char* what) {
    if (!ok) {
      std::fprintf(stderr, "FAILED: %s\n", what);
      ++failures;
    }
  };
  auto loaded = cmoe::io::load_policy(std::string(CMOE_GOLDEN_DIR) + "/exported_small_policy.json");
  check(loaded.ok(), "the policy file loads");
  if (!loaded.ok()) return 1;
  const cmoe::PolicyPackage& p = loaded.value();
  auto ws = cmoe::make_workspace(p.network, 1, cmoe::WorkspaceKind::Inference);
  constexpr cmoe::Index n_obs = small_policy::Policy::kObservations, n_act = small_policy::Policy::kActions;
  check(n_obs == p.network.layout().actor_size && n_act == 12, "sizes");

  // bit for bit against act(), on the test vector's observation and on others
  cmoe::Rng rng(3);
  cmoe::Vector<float> obs(n_obs);
  float action[n_act], gate[small_policy::Policy::kExperts];
  bool same = true, finite = true;
  for (int k = 0; k < 20; ++k) {
    if (k == 0) obs = p.test.observation;
    else cmoe::fill_normal(rng, obs);
    if (k == 19) obs *= 30.0f;
    const cmoe::Vector<float> want = cmoe::act(p.network, ws, obs);
    embedded.act(obs.data(), action, gate);
    same = same && std::memcmp(action, want.data(), sizeof action) == 0;
    same = same && std::memcmp(gate, cmoe::gate_weights(ws).data(), sizeof gate) == 0;
    for (float a : action) finite = finite && std::isfinite(a);
  }
  check(same, "the embedded policy's actions and gate weights are the loaded model's, bit for bit");
  check(finite, "finite actions");

  // the test vector as constants, reproduced (the twin's action, within the file's tolerance)
  embedded.act(small_policy::kTestObservation, action);
  bool reproduces = true;
  for (cmoe::Index i = 0; i < n_act; ++i) {
    const double e = small_policy::kTestAction[i];
    reproduces = reproduces && std::abs(action[i] - e) <= small_policy::kTestTolerance * (1.0 + std::abs(e));
    reproduces = reproduces && small_policy::kTestAction[i] == p.test.action(i);
  }
  check(reproduces, "the embedded test vector reproduces");

  // the spec as constants
  bool spec = small_policy::kActionScale == p.spec.robot.action_scale && small_policy::kPolicyDt == p.spec.robot.policy_dt() &&
              small_policy::kHeightScale == p.spec.observation.height_scale && small_policy::kHistory == p.spec.observation.history;
  for (std::size_t i = 0; i < 12; ++i) {
    const cmoe::JointSpec& j = p.spec.robot.joints[i];
    spec = spec && j.name == small_policy::kJointNames[i] && j.default_position == small_policy::kDefaultPositions[i] &&
           j.kp == small_policy::kKp[i] && j.kd == small_policy::kKd[i] && j.lower == small_policy::kLower[i] &&
           j.upper == small_policy::kUpper[i];
  }
  check(spec, "the embedded spec is the file's");

  // no heap
  if (cmoe::test::alloc_counting_available()) {
    cmoe::test::AllocationWindow w;
    for (int k = 0; k < 10; ++k) embedded.act(small_policy::kTestObservation, action, gate);
    check(w.count() == 0, "the embedded policy allocates nothing");
  }
  if (failures == 0) std::printf("embedded policy: ok\n");
  return failures == 0 ? 0 : 1;
}
