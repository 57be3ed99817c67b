// SPDX-License-Identifier: BSD-3-Clause
// Zero heap allocations on the batch-1 inference path, counted at the malloc level.
#include "cmoe/deploy/controller.hpp"
#include "cmoe/nn.hpp"

#include "../support/alloc_counter.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <memory>
#include <vector>

using namespace cmoe;
using namespace cmoe::test;

TEST_CASE("the allocation counter sees allocations (so a zero below means something)") {
  if (!alloc_counting_available()) {
    MESSAGE("allocation counting unavailable in this build (sanitizer); skipped");
    return;
  }
  AllocationWindow w;
  std::vector<float>* v = new std::vector<float>(1000);
  Matrix<float>* m = new Matrix<float>(50, 50);
  const long n = w.count();
  delete v;
  delete m;
  CHECK(n >= 3);
}

TEST_CASE("batch-1 inference allocates nothing") {
  if (!alloc_counting_available()) {
    MESSAGE("allocation counting unavailable in this build (sanitizer); skipped");
    return;
  }
  Rng rng(1);
  // an official-size expert actor and a state encoder with ELU after its last layer
  const Mlp<float> actor = make_mlp<float>({157, 512, 256, 128, 12}, Activation::ELU, rng);
  const Mlp<float> encoder =
      make_mlp<float>({450, 128, 64, 32}, Activation::ELU, rng, Activation::ELU);
  auto ws_a = make_workspace(actor, 1);
  auto ws_e = make_workspace(encoder, 1);
  Vector<float> x(157), xe(450), logits(5), probs(5), z(16), zn(16), lp(1), sigma(12), act(12);
  fill_normal(rng, x);
  fill_normal(rng, xe);
  fill_normal(rng, logits);
  fill_normal(rng, z);
  sigma.setOnes();
  const Linear<float> lin = [&] {
    Linear<float> l(157, 128);
    init_default(l, rng);
    return l;
  }();
  Vector<float> ylin(128);
  EmpiricalNormalizer<float> nz(157);

  long count = 0;
  {
    AllocationWindow w;
    for (int i = 0; i < 10; ++i) {
      auto y = forward(actor, ws_a, x);
      act = y;
      forward(encoder, ws_e, xe);
      forward(lin, x, ylin);
      softmax<float>(logits, probs);
      log_softmax<float>(logits, probs);
      l2_normalize<float>(z, zn);
      gaussian_log_prob<float>(act, sigma, act, lp);
      normalize(nz, x, x);
    }
    count = w.count();
  }
  CHECK(count == 0);
  CHECK(act.allFinite());
}

#include "cmoe/policy/actor_critic.hpp"

TEST_CASE("the official CMoE batch-1 policy step allocates nothing") {
  if (!alloc_counting_available()) {
    MESSAGE("allocation counting unavailable in this build (sanitizer); skipped");
    return;
  }
  Rng rng(3);
  for (PolicyVariant v : {PolicyVariant::CMoE, PolicyVariant::VanillaMoE, PolicyVariant::Base}) {
    INFO("variant " << std::string(to_string(v)));
    const ActorCritic<float> m = make_actor_critic<float>(official_config(v), rng);
    auto ws = make_workspace(m, 1, WorkspaceKind::Inference);
    Vector<float> obs(527), out(12);
    fill_normal(rng, obs);
    long count = 0;
    {
      AllocationWindow w;
      for (int i = 0; i < 5; ++i) out = act(m, ws, obs);
      out = act(m, ws, obs, ExpertAblation{1, true});
      count = w.count();
    }
    CHECK(count == 0);
    CHECK(out.allFinite());
  }
}

TEST_CASE("the deploy controller's step allocates nothing: good ticks, faults, hold, damping, reset") {
  if (!alloc_counting_available()) {
    MESSAGE("allocation counting unavailable in this build (sanitizer); skipped");
    return;
  }
  Rng rng(5);
  auto model = std::make_shared<const ActorCritic<float>>(make_actor_critic<float>(official_config(), rng));
  auto made = make_controller(paper_policy_spec(), model);
  REQUIRE(made.ok());
  PolicyController c = std::move(made).value();
  const PolicySpec& spec = c.spec();
  std::vector<double> q(12), qd(12, 0.1);
  std::vector<float> heights(77, 0.02f);
  for (std::size_t i = 0; i < 12; ++i) q[i] = spec.robot.joints[i].default_position;
  Measurement m;
  m.joint_positions = q.data();
  m.joint_velocities = qd.data();
  m.heights = heights.data();
  m.command = Eigen::Vector3d(0.8, 0, 0);
  long count = 0;
  {
    AllocationWindow w;
    for (int i = 0; i < 5; ++i) (void)c.step(m);  // good ticks
    q[2] = std::nan("");
    for (int i = 0; i < 40; ++i) (void)c.step(m);  // a fault: hold, then damping
    q[2] = 0.0;
    c.reset();
    (void)c.step(m);
    count = w.count();
  }
  CHECK(count == 0);
  CHECK(c.stats().good_ticks == 6);
  CHECK(c.output().mode == ControllerMode::Running);
}
