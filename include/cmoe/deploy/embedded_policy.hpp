// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The inference part of an actor-critic (both estimators' encoders, the gate, the expert
/// actors) over weights in static storage: what `tools/cmoe_embed` writes a model file as, for
/// controllers with no heap and no file system. An `EmbeddedNetwork` is a table of pointers
/// into one constant float array (each tensor 64-byte aligned, column-major as in a model file)
/// and the sizes; `embedded_act` runs it at batch 1 in a caller-provided scratch array of
/// `embedded_scratch_size` floats. Nothing here allocates or throws.
///
/// The arithmetic is the library's own, operation for operation (the same Eigen GEMV on the
/// same column-major weights, bias, activation, softmax and mixture in expert order), so an
/// embedded policy gives the loaded model's actions bit for bit (a test compares them).
///
/// Past fp32: layers may hold their weights as bf16 or int8 (`WeightFormat`, converted as they
/// are read; `make_embedded_view(model, format)` builds them), which at batch 1 moves half or a
/// quarter of the bytes, and `embedded_act` can skip experts the gate gives less than a
/// threshold (gate-sparse inference, with the weight left out reported).

#include "cmoe/core/config.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/nn/activation.hpp"
#include "cmoe/nn/reduced_precision.hpp"
#include "cmoe/nn/softmax.hpp"

CMOE_EIGEN_INCLUDE_BEGIN  // GCC bug 105593, see core/types.hpp
#include <Eigen/Core>
CMOE_EIGEN_INCLUDE_END

#include <algorithm>  // max
#include <cstdint>    // uint16_t, int8_t

namespace cmoe {

struct EmbeddedLinear {
  const float* W = nullptr;  ///< F32 weights (n_out x n_in), column-major
  const float* b = nullptr;  ///< bias (n_out), always fp32
  Index n_out = 0, n_in = 0;
  WeightFormat format = WeightFormat::F32;
  const std::uint16_t* W16 = nullptr;  ///< BF16 weights, panel layout (nn/reduced_precision.hpp)
  const std::int8_t* W8 = nullptr;     ///< Int8 codes, panel layout
  const float* scale = nullptr;        ///< Int8: one per output row
  /// Bytes of weights and bias read per call.
  Index weight_bytes() const noexcept {
    if (format == WeightFormat::F32) return 4 * n_out * n_in + 4 * n_out;
    const Index per = format == WeightFormat::BF16 ? 2 : 1;
    return per * panel_storage_size(n_out, n_in) + 4 * n_out * (format == WeightFormat::Int8 ? 2 : 1);
  }
};

struct EmbeddedMlp {
  const EmbeddedLinear* layers = nullptr;
  Index n_layers = 0;
  Activation hidden = Activation::ELU;       ///< after every layer but the last
  Activation output = Activation::Identity;  ///< after the last
  Index n_in() const noexcept { return n_layers > 0 ? layers[0].n_in : 0; }
  Index n_out() const noexcept { return n_layers > 0 ? layers[n_layers - 1].n_out : 0; }
  Index max_width() const noexcept {
    Index w = n_in();
    for (Index k = 0; k < n_layers; ++k) w = std::max(w, layers[k].n_out);
    return w;
  }
};

/// An actor's inference graph: [o_t, v̂, z_H, heights, z_E] from the actor observation through
/// the estimators' encoders, then the gate's softmax weights and the experts' weighted sum
/// (Base: one expert, weight 1; Vanilla MoE: no terrain encoder).
struct EmbeddedNetwork {
  Index frame_size = 0;    ///< o_t (45)
  Index history_size = 0;  ///< the history the state encoder reads (450)
  Index n_heights = 0;     ///< 77
  Index n_actions = 0;     ///< 12
  EmbeddedMlp state_encoder;
  EmbeddedLinear state_mu, state_velocity;
  EmbeddedMlp terrain_encoder;  ///< n_layers 0 when there is none
  EmbeddedLinear terrain_mu;
  EmbeddedMlp gate;             ///< n_layers 0 for Base
  const EmbeddedMlp* experts = nullptr;
  Index n_experts = 0;

  Index n_observation() const noexcept { return history_size + n_heights; }
  Index n_policy_input() const noexcept {
    return frame_size + state_velocity.n_out + state_mu.n_out + n_heights + (terrain_encoder.n_layers > 0 ? terrain_mu.n_out : 0);
  }
};

namespace detail {
// the scratch layout: every part starts on a 64-byte boundary (16 floats), as the library's
// workspaces do, so that Eigen takes the same vectorised paths over them
constexpr Index embedded_pad(Index n) noexcept { return (n + 15) / 16 * 16; }
struct EmbeddedScratchLayout {
  Index a = 0, b = 0, x = 0, v = 0, z = 0, ze = 0, weights = 0, logits = 0, sum = 0, size = 0;
};
inline EmbeddedScratchLayout embedded_layout(const EmbeddedNetwork& n) noexcept {
  Index w = std::max({n.state_encoder.max_width(), n.terrain_encoder.max_width(), n.gate.max_width()});
  for (Index i = 0; i < n.n_experts; ++i) w = std::max(w, n.experts[i].max_width());
  EmbeddedScratchLayout L;
  Index at = 0;
  auto take = [&at](Index size) {
    const Index here = at;
    at += embedded_pad(std::max<Index>(1, size));
    return here;
  };
  L.a = take(w);
  L.b = take(w);
  L.x = take(n.n_policy_input());
  L.v = take(n.state_velocity.n_out);
  L.z = take(n.state_mu.n_out);
  L.ze = take(n.terrain_mu.n_out);
  L.weights = take(n.n_experts);
  L.logits = take(n.n_experts);
  L.sum = take(n.n_actions);
  L.size = at;
  return L;
}
}  // namespace detail

/// Floats of scratch `embedded_act` needs for `n` (the array 64-byte aligned).
inline Index embedded_scratch_size(const EmbeddedNetwork& n) noexcept { return detail::embedded_layout(n).size; }

namespace detail {
// y = W x + b (bf16), y = diag(scale) Q x + b (int8: the row scale applied once, at the end)
inline void embedded_linear_bf16(const EmbeddedLinear& L, const float* x, float* y) noexcept {
  panel_gemv(L.W16, L.n_out, L.n_in, x, y);
  for (Index i = 0; i < L.n_out; ++i) y[i] += L.b[i];
}
inline void embedded_linear_int8(const EmbeddedLinear& L, const float* x, float* y) noexcept {
  panel_gemv(L.W8, L.n_out, L.n_in, x, y);
  for (Index i = 0; i < L.n_out; ++i) y[i] = L.scale[i] * y[i] + L.b[i];
}
// y = W x + b
inline void embedded_linear(const EmbeddedLinear& L, const float* x, float* y_out) noexcept {
  if (L.format == WeightFormat::BF16) return embedded_linear_bf16(L, x, y_out);
  if (L.format == WeightFormat::Int8) return embedded_linear_int8(L, x, y_out);
  Eigen::Map<const Matrix<float>> W(L.W, L.n_out, L.n_in);
  Eigen::Map<const Vector<float>> bias(L.b, L.n_out);
  Eigen::Map<const Vector<float>> x_(x, L.n_in);
  Eigen::Map<Vector<float>> y(y_out, L.n_out);
  y.noalias() = W * x_;
  y += bias;
}
// runs `m` on x (m.n_in()) with the two ping-pong buffers; returns the buffer holding the output
inline const float* embedded_mlp(const EmbeddedMlp& m, const float* x, float* a, float* b) noexcept {
  const float* in = x;
  float* out = a;
  for (Index k = 0; k < m.n_layers; ++k) {
    const EmbeddedLinear& L = m.layers[k];
    embedded_linear(L, in, out);
    activate(k + 1 == m.n_layers ? m.output : m.hidden, Eigen::Map<Vector<float>>(out, L.n_out));
    in = out;
    out = out == a ? b : a;
  }
  return in;
}
}  // namespace detail

/// The action mean (n_actions) for one actor observation (n_observation()), with the gate
/// weights written to `gate_weights` (n_experts) when given. `scratch` holds
/// embedded_scratch_size(n) floats, 64-byte aligned.
///
/// Gate-sparse inference: experts whose gate weight is below `gate_threshold` are not run (the
/// others keep their weights: no renormalisation; the expert with the largest weight always
/// runs). Returns the gate weight left out, m; the
/// action then differs from the dense one by sum over the skipped experts of w_i f_i(x), at most
/// m max_i |f_i(x)| in every component. 0 (the default) runs every expert, bit for bit as before.
CMOE_REALTIME inline float embedded_act(const EmbeddedNetwork& n, float* scratch, const float* observation, float* action,
                                        float* gate_weights = nullptr, float gate_threshold = 0.0f) noexcept {
  const detail::EmbeddedScratchLayout L = detail::embedded_layout(n);
  float* a = scratch + L.a;
  float* b = scratch + L.b;
  float* x = scratch + L.x;  // the policy input
  float* v = scratch + L.v;
  float* z = scratch + L.z;
  float* ze = scratch + L.ze;
  float* weights = scratch + L.weights;
  float* sum = scratch + L.sum;
  // the estimators
  const float* h = detail::embedded_mlp(n.state_encoder, observation, a, b);
  detail::embedded_linear(n.state_mu, h, z);
  detail::embedded_linear(n.state_velocity, h, v);
  Index at = 0;
  for (Index i = 0; i < n.frame_size; ++i) x[at++] = observation[i];
  for (Index i = 0; i < n.state_velocity.n_out; ++i) x[at++] = v[i];
  for (Index i = 0; i < n.state_mu.n_out; ++i) x[at++] = z[i];
  const float* heights = observation + n.history_size;
  for (Index i = 0; i < n.n_heights; ++i) x[at++] = heights[i];
  if (n.terrain_encoder.n_layers > 0) {
    const float* ht = detail::embedded_mlp(n.terrain_encoder, heights, a, b);
    detail::embedded_linear(n.terrain_mu, ht, ze);
    for (Index i = 0; i < n.terrain_mu.n_out; ++i) x[at++] = ze[i];
  }
  // the gate
  Eigen::Map<Vector<float>> wv(weights, std::max<Index>(1, n.n_experts));
  if (n.gate.n_layers > 0) {
    const float* logits = detail::embedded_mlp(n.gate, x, a, b);
    Eigen::Map<const Vector<float>> lg(logits, n.n_experts);
    Eigen::Map<Vector<float>> tmp(scratch + L.logits, n.n_experts);
    tmp = lg;  // (softmax reads its input while it writes: the logits live in a ping-pong buffer)
    softmax<float>(tmp, wv);
  } else {
    wv.setOnes();
  }
  // the experts' weighted sum, in expert order
  Eigen::Map<Vector<float>> y(sum, n.n_actions);
  y.setZero();
  float skipped = 0.0f;
  Index top = 0;  // the expert with the largest weight always runs, whatever the threshold
  for (Index i = 1; i < n.n_experts; ++i)
    if (wv(i) > wv(top)) top = i;
  for (Index i = 0; i < n.n_experts; ++i) {
    if (i != top && wv(i) < gate_threshold) {  // (a NaN weight is not below: it runs, and shows in the action)
      skipped += wv(i);
      continue;
    }
    const float* fi = detail::embedded_mlp(n.experts[i], x, a, b);
    Eigen::Map<const Vector<float>> f(fi, n.n_actions);
    y += wv(i) * f;
  }
  for (Index i = 0; i < n.n_actions; ++i) action[i] = y(i);
  if (gate_weights != nullptr)
    for (Index i = 0; i < n.n_experts; ++i) gate_weights[i] = wv(i);
  return skipped;
}

}  // namespace cmoe
