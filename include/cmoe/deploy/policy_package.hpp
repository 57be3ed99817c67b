// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// A deployable policy: the network, the PolicySpec it was trained under, and a test vector (an
/// actor observation and the action the network must give for it). A policy file (kind
/// "cmoe_policy", io/deploy_formats.hpp) stores all three; loading checks the test vector, so a
/// file whose weights were damaged, converted with another layout, or run with other numerics
/// is refused before it drives a robot. The test vector's action comes from whoever wrote the
/// file: the PyTorch twin for an exported checkpoint (an independent implementation), or the
/// network itself for a file saved from C++.

#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/deploy/policy_spec.hpp"
#include "cmoe/policy/actor_critic.hpp"

#include <algorithm>  // max
#include <cmath>      // abs, isfinite
#include <string>     // string, to_string

namespace cmoe {

struct PolicyTestVector {
  Vector<float> observation;  ///< an actor observation (n_actor_obs)
  Vector<float> action;       ///< the action mean the network gives for it (n_actions)
  double tolerance = 1e-5;    ///< |got - expected| <= tolerance (1 + |expected|), per value
  bool empty() const noexcept { return observation.size() == 0; }
};

struct PolicyPackage {
  using Scalar = float;

  ActorCritic<float> network;
  PolicySpec spec;
  PolicyTestVector test;

  /// The network's tensors, under the network's names.
  template <class Self, class F>
  static void visit(Self& self, const std::string& prefix, F&& f) {
    ActorCritic<float>::visit(self.network, prefix, f);
  }
};

/// The test vector of `network` at `observation`: the network's own action (for files saved
/// from C++; an exporter writes its reference implementation's instead).
inline PolicyTestVector make_test_vector(const ActorCritic<float>& network, const Vector<float>& observation,
                                         double tolerance = 1e-5) {
  auto ws = make_workspace(network, 1, WorkspaceKind::Inference);
  PolicyTestVector t;
  t.observation = observation;
  t.action = act(network, ws, observation);
  t.tolerance = tolerance;
  return t;
}

/// Checks that the parts fit together: a valid spec, the network's observation config the
/// spec's, a test vector of the network's sizes with finite values.
inline Status validate(const PolicyPackage& p) {
  if (Status s = validate(p.spec); !s) return s;
  if (!(p.network.config.observation == p.spec.observation))
    return make_error(ErrorCode::ShapeMismatch, "spec/observation", "the network's observation config", "another",
                      "the spec must be the one the network was trained under");
  if (p.test.empty()) return {};
  const Index n_obs = p.network.layout().actor_size, n_act = p.network.config.observation.n_actions;
  if (p.test.observation.size() != n_obs)
    return make_error(ErrorCode::ShapeMismatch, "test_vector/observation", std::to_string(n_obs) + " values",
                      std::to_string(p.test.observation.size()));
  if (p.test.action.size() != n_act)
    return make_error(ErrorCode::ShapeMismatch, "test_vector/action", std::to_string(n_act) + " values",
                      std::to_string(p.test.action.size()));
  if (!p.test.observation.allFinite() || !p.test.action.allFinite())
    return make_error(ErrorCode::NonFinite, "test_vector", "finite values", "NaN or Inf");
  if (!(p.test.tolerance > 0 && p.test.tolerance < 1))
    return make_error(ErrorCode::OutOfRange, "test_vector/tolerance", "in (0, 1)", std::to_string(p.test.tolerance));
  return {};
}

/// Runs the network on the test vector's observation and compares with its action; the error
/// names the first value off, what it is and what it should be. An empty test vector passes.
inline Status check_test_vector(const PolicyPackage& p) {
  if (Status s = validate(p); !s) return s;
  if (p.test.empty()) return {};
  auto ws = make_workspace(p.network, 1, WorkspaceKind::Inference);
  const Vector<float> got = act(p.network, ws, p.test.observation);
  for (Index i = 0; i < got.size(); ++i) {
    const double e = p.test.action(i), g = got(i);
    if (!(std::abs(g - e) <= p.test.tolerance * (1.0 + std::abs(e))))
      return make_error(ErrorCode::TestVectorMismatch, "test_vector/action/" + std::to_string(i), std::to_string(e),
                        std::to_string(g), "the network does not reproduce its test vector");
  }
  return {};
}

}  // namespace cmoe
