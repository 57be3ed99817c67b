// SPDX-License-Identifier: BSD-3-Clause
// Built with EIGEN_RUNTIME_NO_MALLOC: with heap allocation forbidden, any Eigen allocation on
// these paths trips Eigen's assertion and the test aborts. Assertions stay on in this target.
#undef NDEBUG
#ifndef EIGEN_RUNTIME_NO_MALLOC
#define EIGEN_RUNTIME_NO_MALLOC
#endif

#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include "cmoe/deploy/controller.hpp"
#include "cmoe/nn.hpp"
#include "cmoe/policy/actor_critic.hpp"

#include <memory>

using namespace cmoe;

namespace {
struct NoMalloc {
  NoMalloc() { Eigen::internal::set_is_malloc_allowed(false); }
  ~NoMalloc() { Eigen::internal::set_is_malloc_allowed(true); }
};
}  // namespace

TEST_CASE("batch-1 Mlp forward, activations, softmax and Gaussian do not touch Eigen's heap") {
  Rng rng(2);
  const Mlp<float> actor = make_mlp<float>({157, 512, 256, 128, 12}, Activation::ELU, rng);
  auto ws = make_workspace(actor, 1);
  Vector<float> x(157), logits(5), probs(5), sigma(12), lp(1), out(12);
  fill_normal(rng, x);
  fill_normal(rng, logits);
  sigma.setOnes();
  {
    NoMalloc guard;
    for (int i = 0; i < 5; ++i) {
      out = forward(actor, ws, x);
      softmax<float>(logits, probs);
      log_softmax<float>(logits, probs);
      gaussian_log_prob<float>(out, sigma, out, lp);
      gaussian_entropy<float>(sigma, lp);
    }
  }
  CHECK(out.allFinite());
  CHECK(Eigen::internal::is_malloc_allowed());
}

TEST_CASE("the guard itself works: a forbidden allocation is detected") {
  // is_malloc_allowed reflects the switch; the abort path itself is Eigen's
  {
    NoMalloc guard;
    CHECK_FALSE(Eigen::internal::is_malloc_allowed());
  }
  CHECK(Eigen::internal::is_malloc_allowed());
}

TEST_CASE("the official CMoE batch-1 policy step does not touch Eigen's heap") {
  Rng rng(4);
  const ActorCritic<float> m = make_actor_critic<float>(official_config(), rng);
  auto ws = make_workspace(m, 1, WorkspaceKind::Inference);
  Vector<float> obs(527), out(12);
  fill_normal(rng, obs);
  {
    NoMalloc guard;
    for (int i = 0; i < 3; ++i) out = act(m, ws, obs);
  }
  CHECK(out.allFinite());
}

TEST_CASE("the deploy controller's step does not touch Eigen's heap") {
  Rng rng(6);
  auto model = std::make_shared<const ActorCritic<float>>(make_actor_critic<float>(official_config(), rng));
  auto made = make_controller(paper_policy_spec(), model);
  REQUIRE(made.ok());
  PolicyController c = std::move(made).value();
  double q[12] = {}, qd[12] = {};
  float heights[77] = {};
  Measurement m;
  m.joint_positions = q;
  m.joint_velocities = qd;
  m.heights = heights;
  {
    NoMalloc guard;
    for (int i = 0; i < 3; ++i) (void)c.step(m);
    m.heights = nullptr;
    for (int i = 0; i < 30; ++i) (void)c.step(m);
    c.reset();
  }
  CHECK(c.output().mode == ControllerMode::Damping);
  CHECK(c.stats().good_ticks == 3);
}
