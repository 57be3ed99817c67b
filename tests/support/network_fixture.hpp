// SPDX-License-Identifier: BSD-3-Clause
#pragma once

// Builds the actor-critics of the network fixtures: the config through the library's own
// reader, the weights by the hashed rule the generator used. The building is compiled once, in
// network_fixture.cpp, so that the test files do not each instantiate the model-file reader.

#include "cmoe/policy/actor_critic.hpp"

#include "approx.hpp"
#include "golden.hpp"
#include "hashed_weights.hpp"

#include <doctest/doctest.h>

#include <string>

namespace cmoe::test {

/// The float actor-critic a fixture's config describes, with hashed weights.
ActorCritic<float> fixture_model(const Json& config);

/// The same in double (the hashed values are rounded to float first, as the generator does).
ActorCritic<double> fixture_model_double(const Json& config);

/// Loads a model file of the golden directory (name relative to it).
ActorCritic<float> golden_model_file(const std::string& name);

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
