// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// An EmbeddedNetwork over a loaded actor-critic's own storage (host side: the tables live in
/// vectors): what `tools/cmoe_embed` writes, without the code generation. The embed tool sizes
/// its scratch with it, and the tests run `embedded_act` on it against `act()`.

#include "cmoe/core/types.hpp"
#include "cmoe/deploy/embedded_policy.hpp"
#include "cmoe/policy/actor_critic.hpp"

#include <vector>  // vector

namespace cmoe {

/// The tables of an EmbeddedNetwork pointing into a model (which must outlive the view, and not
/// move: the pointers are to its matrices).
struct EmbeddedView {
  std::vector<std::vector<EmbeddedLinear>> layer_sets;  ///< one per Mlp
  std::vector<EmbeddedMlp> experts;
  EmbeddedNetwork network;
};

inline EmbeddedView make_embedded_view(const ActorCritic<float>& m) {
  EmbeddedView v;
  v.layer_sets.reserve(3 + m.actors.experts.size());
  auto lin = [](const Linear<float>& l) { return EmbeddedLinear{l.W.data(), l.b.data(), l.n_out(), l.n_in()}; };
  auto mlp = [&](const Mlp<float>& mm) {
    v.layer_sets.emplace_back();
    for (const auto& l : mm.layers) v.layer_sets.back().push_back(lin(l));
    return EmbeddedMlp{v.layer_sets.back().data(), static_cast<Index>(mm.layers.size()), mm.hidden, mm.output};
  };
  const ObservationLayout L = m.layout();
  EmbeddedNetwork& n = v.network;
  n.frame_size = L.frame_size;
  n.history_size = L.history_size;
  n.n_heights = L.n_heights;
  n.n_actions = m.config.observation.n_actions;
  n.state_encoder = mlp(m.state_estimator.encoder);
  n.state_mu = lin(m.state_estimator.fc_mu);
  n.state_velocity = lin(m.state_estimator.fc_explicit);
  if (m.config.has_terrain_estimator()) {
    n.terrain_encoder = mlp(m.terrain_estimator.encoder);
    n.terrain_mu = lin(m.terrain_estimator.fc_mu);
  }
  if (m.config.has_gate()) n.gate = mlp(m.gate.net);
  for (const auto& e : m.actors.experts) v.experts.push_back(mlp(e));
  n.experts = v.experts.data();
  n.n_experts = static_cast<Index>(v.experts.size());
  return v;
}

}  // namespace cmoe
