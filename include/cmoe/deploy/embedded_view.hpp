// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// An EmbeddedNetwork over a loaded actor-critic's own storage (host side: the tables live in
/// vectors): what `tools/cmoe_embed` writes, without the code generation. The embed tool sizes
/// its scratch with it, and the tests run `embedded_act` on it against `act()`. With a reduced
/// WeightFormat the view converts and holds the weights itself: the host-side reduced-precision
/// policy (the view must not be copied then: its tables point into its own vectors; moving it
/// is fine).

#include "cmoe/core/types.hpp"
#include "cmoe/deploy/embedded_policy.hpp"
#include "cmoe/policy/actor_critic.hpp"

#include <algorithm>  // clamp
#include <cmath>      // isfinite, nearbyint
#include <cstdint>    // uint16_t, int8_t
#include <limits>     // quiet_NaN
#include <vector>     // vector

namespace cmoe {

/// The tables of an EmbeddedNetwork pointing into a model (which must outlive the view, and not
/// move: the pointers are to its matrices).
struct EmbeddedView {
  std::vector<std::vector<EmbeddedLinear>> layer_sets;  ///< one per Mlp
  std::vector<EmbeddedMlp> experts;
  EmbeddedNetwork network;
  // the converted weights of a reduced format (empty for F32, which points into the model)
  std::vector<std::vector<std::uint16_t>> bf16;
  std::vector<std::vector<std::int8_t>> int8;
  std::vector<std::vector<float>> scales;

  EmbeddedView() = default;
  EmbeddedView(EmbeddedView&&) = default;  // (the tables' pointers stay valid: vectors move their buffers)
  EmbeddedView& operator=(EmbeddedView&&) = default;
  EmbeddedView(const EmbeddedView&) = delete;  // a copy's tables would point into the original
  EmbeddedView& operator=(const EmbeddedView&) = delete;

  /// Bytes of weights and biases one call reads (every layer once; all experts).
  Index weight_bytes() const noexcept {
    const EmbeddedNetwork& n = network;
    Index b = 0;
    const auto mlp = [&b](const EmbeddedMlp& m) {
      for (Index k = 0; k < m.n_layers; ++k) b += m.layers[k].weight_bytes();
    };
    mlp(n.state_encoder);
    b += n.state_mu.weight_bytes() + n.state_velocity.weight_bytes();
    mlp(n.terrain_encoder);
    if (n.terrain_encoder.n_layers > 0) b += n.terrain_mu.weight_bytes();
    mlp(n.gate);
    for (Index i = 0; i < n.n_experts; ++i) mlp(n.experts[i]);
    return b;
  }
};

namespace detail {
// the bf16 weights of one matrix (n_out x n_in, column-major) in the panel layout
inline void pack_bf16(const Matrix<float>& W, std::vector<std::uint16_t>& w) {
  const Index m = W.rows(), n = W.cols();
  w.assign(static_cast<std::size_t>(panel_storage_size(m, n)), 0);
  for (Index j = 0; j < n; ++j)
    for (Index i = 0; i < m; ++i) w[static_cast<std::size_t>(panel_offset_bf16(i, j, n))] = float_to_bf16(W(i, j));
}
// the int8 codes of one matrix in the panel layout and its row scales (max |W_row| / 127; a
// zero row gets scale 1 and zero codes; a row with a NaN or Inf gets a NaN scale, so the
// layer's output is NaN there, as the fp32 layer's would be)
inline void quantize_int8(const Matrix<float>& W, std::vector<std::int8_t>& q, std::vector<float>& scale) {
  const Index m = W.rows(), n = W.cols();
  q.assign(static_cast<std::size_t>(panel_storage_size(m, n)), 0);
  scale.assign(static_cast<std::size_t>(m), 1.0f);
  for (Index i = 0; i < m; ++i) {
    const float amax = W.row(i).cwiseAbs().maxCoeff();
    if (!std::isfinite(amax)) {
      scale[static_cast<std::size_t>(i)] = std::numeric_limits<float>::quiet_NaN();
      continue;
    }
    if (amax == 0.0f) continue;
    const float s = amax / 127.0f;
    scale[static_cast<std::size_t>(i)] = s;
    for (Index j = 0; j < n; ++j) {
      const float r = std::nearbyint(W(i, j) / s);
      q[static_cast<std::size_t>(panel_offset(i, j, n))] = static_cast<std::int8_t>(std::clamp(r, -127.0f, 127.0f));
    }
  }
}
}  // namespace detail

/// The view of `m` with its weights in `format` (F32: pointers into the model; BF16 / Int8: the
/// converted weights held by the view, biases still the model's).
inline EmbeddedView make_embedded_view(const ActorCritic<float>& m, WeightFormat format = WeightFormat::F32) {
  EmbeddedView v;
  v.layer_sets.reserve(3 + m.actors.experts.size());
  auto lin = [&v, format](const Linear<float>& l) {
    EmbeddedLinear e{l.W.data(), l.b.data(), l.n_out(), l.n_in()};
    e.format = format;
    if (format == WeightFormat::BF16) {
      v.bf16.emplace_back();
      detail::pack_bf16(l.W, v.bf16.back());
      e.W16 = v.bf16.back().data();
      e.W = nullptr;
    } else if (format == WeightFormat::Int8) {
      v.int8.emplace_back();
      v.scales.emplace_back();
      detail::quantize_int8(l.W, v.int8.back(), v.scales.back());
      e.W8 = v.int8.back().data();
      e.scale = v.scales.back().data();
      e.W = nullptr;
    }
    return e;
  };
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
