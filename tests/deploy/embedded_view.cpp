// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/deploy/embedded_policy.hpp"
#include "cmoe/deploy/embedded_view.hpp"
#include "cmoe/policy/actor_critic.hpp"

#include <doctest/doctest.h>

#include <cstring>
#include <string>
#include <vector>

using namespace cmoe;

TEST_CASE("the embedded runtime gives act()'s actions and gate weights bit for bit, every variant, official sizes") {
  Rng rng(11);
  for (PolicyVariant v : {PolicyVariant::CMoE, PolicyVariant::VanillaMoE, PolicyVariant::Base}) {
    INFO(std::string(to_string(v)));
    const ActorCritic<float> m = make_actor_critic<float>(official_config(v), rng);
    const EmbeddedView view = make_embedded_view(m);
    REQUIRE(view.network.n_observation() == 527);
    REQUIRE(view.network.n_policy_input() == m.n_policy_input());
    auto ws = make_workspace(m, 1, WorkspaceKind::Inference);
    struct alignas(64) Scratch {
      float f[16384];
    };
    REQUIRE(embedded_scratch_size(view.network) <= 16384);
    static Scratch scratch;
    Vector<float> obs(527);
    for (int k = 0; k < 12; ++k) {
      fill_normal(rng, obs);
      if (k == 11) obs *= 40.0f;  // far out: the activations saturate
      const Vector<float> want = act(m, ws, obs);
      float got[12], w[5] = {};
      embedded_act(view.network, scratch.f, obs.data(), got, w);
      CHECK(std::memcmp(got, want.data(), sizeof got) == 0);
      if (v != PolicyVariant::Base) {
        const Vector<float> gw = gate_weights(ws);
        CHECK(std::memcmp(w, gw.data(), sizeof(float) * 5) == 0);
      }
    }
  }
}
