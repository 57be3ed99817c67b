// SPDX-License-Identifier: BSD-3-Clause
#pragma once

// Builds the actor-critics of tests/golden/network.json: the config through the library's own
// reader, the weights by the hashed rule the generator used.

#include "cmoe/io/policy_formats.hpp"
#include "cmoe/policy/actor_critic.hpp"

#include "approx.hpp"
#include "golden.hpp"
#include "hashed_weights.hpp"

#include <doctest/doctest.h>

#include <string>

namespace cmoe::test {

template <class S>
ActorCritic<S> fixture_model(const Json& config) {
  auto c = io::read_actor_critic_config(config, "/config");
  REQUIRE_MESSAGE(c.ok(), c.error().message());
  ActorCritic<S> m(c.value());
  fill_hashed(m);
  return m;
}

/// Compares every gradient tensor named in `ref` (name -> tensor) with the views of `grad`.
template <class G>
void check_grads(const G& grad, const Json& ref, double tol) {
  int compared = 0;
  for (const auto& t : tensors(grad)) {
    auto it = ref.find(t.name);
    if (it == ref.end()) continue;
    INFO("gradient " << t.name);
    if (t.rank == 1) {
      CHECK(rel_error(t.flat(), as_vector<typename G::Scalar>(*it)) <= tol);
    } else {
      CHECK(rel_error(t.matrix(), as_matrix<typename G::Scalar>(*it)) <= tol);
    }
    ++compared;
  }
  CHECK(compared == static_cast<int>(ref.size()));
}

}  // namespace cmoe::test
