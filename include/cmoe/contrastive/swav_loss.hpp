// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// CMoE's terrain contrastive loss (the paper's "Terrains Contrastive Learning", SwAV-style):
/// the gate's expert weights and the terrain (heights and z_E) are projected to one space and
/// must predict each other's balanced cluster assignment over K prototypes.
///
///     g_z = normalize(gate_projector(w))           w: gate weights (n_experts)     5 -> 128 -> 64
///     -> 16 e_z = normalize(terrain_projector(h))        h = [heights, z_E] (93), a constant
///                                                                                  93 -> 128 -> 64
///                                                                                  -> 16
///     s_g = C g_z,  s_e = C e_z                    C: prototypes (K x d), rows of unit norm
///     q_g = sinkhorn(s_g), q_e = sinkhorn(s_e)     constants (no gradient)
///     log p = log_softmax(s / tau)                 tau = 0.2, per sample over the K prototypes
///     L = -1/2 mean_{B x K}(q_g log p_e + q_e log p_g)          (the authors' reduction)
///       = -1/(2B) sum_b sum_k (...) / K;  SwavReduction::PerSample drops the 1/K (the paper's J)
///
/// Gradients reach both projectors, the prototypes (unless frozen, as SwAV does for its first
/// iterations) and the gate weights (`d_gate`), from where the caller back-propagates into the
/// gate. The prototypes are re-normalised to unit rows, in place, before every use
/// (`normalize_prototypes`), as the authors' code does under no_grad; the loss then treats C as
/// given.
///
/// state_dict names: gate_projector.{0,2,4}, terrain_projector.{0,2,4}, prototypes.weight.

#include "cmoe/contrastive/sinkhorn.hpp"
#include "cmoe/core/config.hpp"
#include "cmoe/core/rng.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/nn/mlp.hpp"
#include "cmoe/nn/normalize.hpp"
#include "cmoe/nn/parameters.hpp"
#include "cmoe/nn/softmax.hpp"

#include <algorithm>  // max
#include <cmath>      // isfinite
#include <cstdint>    // int64_t
#include <limits>     // numeric_limits
#include <string>     // string
#include <vector>     // vector

namespace cmoe {

namespace detail {
// One visit for the head and its gradient (same member names).
template <class Self, class F>
void visit_contrastive_head(Self& self, const std::string& prefix, F&& f) {
  visit_tensors(self.gate_projector, prefix + "gate_projector.", f);
  visit_tensors(self.terrain_projector, prefix + "terrain_projector.", f);
  f(prefix + "prototypes.weight", self.prototypes);
}
}  // namespace detail

/// Parameters of the contrastive head: the two projectors and the prototypes.
template <class S>
struct ContrastiveHead {
  using Scalar = S;
  Mlp<S> gate_projector;     ///< n_experts -> ... -> d
  Mlp<S> terrain_projector;  ///< n_heights + n_terrain_latent -> ... -> d
  Matrix<S> prototypes;      ///< (K x d)

  ContrastiveHead() = default;
  ContrastiveHead(Index n_experts, Index n_terrain_input, const std::vector<Index>& gate_hidden,
                  const std::vector<Index>& terrain_hidden, Index n_embedding, Index n_prototypes,
                  Activation activation = Activation::ELU) {
    std::vector<Index> g = {n_experts};
    g.insert(g.end(), gate_hidden.begin(), gate_hidden.end());
    g.push_back(n_embedding);
    std::vector<Index> t = {n_terrain_input};
    t.insert(t.end(), terrain_hidden.begin(), terrain_hidden.end());
    t.push_back(n_embedding);
    gate_projector = Mlp<S>(g, activation);
    terrain_projector = Mlp<S>(t, activation);
    prototypes = Matrix<S>::Zero(n_prototypes, n_embedding);
  }

  Index n_prototypes() const noexcept { return prototypes.rows(); }
  Index n_embedding() const noexcept { return prototypes.cols(); }
  bool empty() const noexcept { return prototypes.size() == 0; }

  template <class Self, class F>
  static void visit(Self& self, const std::string& prefix, F&& f) {
    detail::visit_contrastive_head(self, prefix, f);
  }
};

/// PyTorch's initialisation: nn.Linear defaults for the projectors, nn.Embedding's N(0, 1) for
/// the prototypes.
template <class S>
void init_default(ContrastiveHead<S>& h, Rng& rng) {
  for (auto* mlp : {&h.gate_projector, &h.terrain_projector})
    for (auto& l : mlp->layers) init_default(l, rng);
  fill_normal(rng, h.prototypes);
}

template <class S>
struct ContrastiveHeadGrad {
  using Scalar = S;
  MlpGrad<S> gate_projector;
  MlpGrad<S> terrain_projector;
  Matrix<S> prototypes;  ///< (K x d)

  ContrastiveHeadGrad() = default;
  explicit ContrastiveHeadGrad(const ContrastiveHead<S>& h)
      : gate_projector(h.gate_projector),
        terrain_projector(h.terrain_projector),
        prototypes(Matrix<S>::Zero(h.prototypes.rows(), h.prototypes.cols())) {}

  template <class Self, class F>
  static void visit(Self& self, const std::string& prefix, F&& f) {
    detail::visit_contrastive_head(self, prefix, f);
  }
};

template <class S>
ContrastiveHeadGrad<S> make_grad(const ContrastiveHead<S>& h) {
  return ContrastiveHeadGrad<S>(h);
}

/// Re-normalises every prototype (row of C) to unit length in place (F.normalize, eps 1e-12).
template <class S>
void normalize_prototypes(ContrastiveHead<S>& h) noexcept {
  for (Index k = 0; k < h.prototypes.rows(); ++k) {
    const S n = std::max(h.prototypes.row(k).norm(), S(kNormalizeEps));
    h.prototypes.row(k) /= n;
  }
}

/// How the swapped-prediction sum is reduced.
enum class SwavReduction {
  MeanOverSamplesAndPrototypes,  ///< -1/2 mean over B x K (the authors' code, default)
  MeanOverSamples,               ///< -1/(2B) sum over B and K (the paper's J, SwAV's)
};

struct ContrastiveOptions {
  double temperature = 0.2;  ///< tau of log_softmax(score / tau)
  SinkhornOptions sinkhorn;  ///< eps 0.05, 3 iterations
  SwavReduction reduction = SwavReduction::MeanOverSamplesAndPrototypes;
  bool train_prototypes = true;  ///< false: no gradient into the prototypes (frozen)
};

/// SwAV freezes the prototypes for its first updates: true once `update` reaches `freeze_first`.
inline bool prototypes_trainable(std::int64_t update, std::int64_t freeze_first) noexcept {
  return update >= freeze_first;
}

inline Status validate(const ContrastiveOptions& o) {
  if (!(o.temperature > 0.0) || !std::isfinite(o.temperature))
    return make_error(ErrorCode::OutOfRange, "temperature", "> 0", std::to_string(o.temperature));
  return validate(o.sinkhorn);
}

template <class S>
struct ContrastiveWorkspace {
  Index batch = 0;
  MlpWorkspace<S> gate_projector, terrain_projector;
  Matrix<S> g_z, e_z;        ///< normalised projections (d x B)
  Matrix<S> s_g, s_e;        ///< scores (K x B)
  Matrix<S> q_g, q_e;        ///< Sinkhorn assignments (K x B)
  Matrix<S> logp_g, logp_e;  ///< log_softmax(s / tau) (K x B)
  Matrix<S> d_logp, d_s;     ///< backward scratch (K x B)
  Matrix<S> d_z, d_u;        ///< backward scratch (d x B)
  Matrix<S> d_gate;          ///< dL/dw (n_experts x B)
  SinkhornWorkspace<S> sinkhorn;
};

template <class S>
ContrastiveWorkspace<S> make_workspace(const ContrastiveHead<S>& h, Index max_batch) {
  ContrastiveWorkspace<S> ws;
  const Index K = h.n_prototypes(), d = h.n_embedding();
  ws.gate_projector = make_workspace(h.gate_projector, max_batch);
  ws.terrain_projector = make_workspace(h.terrain_projector, max_batch);
  for (auto* m : {&ws.g_z, &ws.e_z, &ws.d_z, &ws.d_u}) *m = Matrix<S>::Zero(d, max_batch);
  for (auto* m : {&ws.s_g, &ws.s_e, &ws.q_g, &ws.q_e, &ws.logp_g, &ws.logp_e, &ws.d_logp, &ws.d_s})
    *m = Matrix<S>::Zero(K, max_batch);
  ws.d_gate = Matrix<S>::Zero(h.gate_projector.n_in(), max_batch);
  ws.sinkhorn = make_sinkhorn_workspace<S>(K, max_batch);
  return ws;
}

/// The outcome of one contrastive-loss evaluation.
struct ContrastiveLoss {
  double loss = 0;
  SinkhornReport assignment_gate;     ///< Sinkhorn on the gate scores
  SinkhornReport assignment_terrain;  ///< Sinkhorn on the terrain scores
  Status status;                      ///< NonFinite when an input or projection held NaN/Inf
};

/// The contrastive loss for gate weights (n_experts x B) and terrain inputs [heights, z_E]
/// (n_terrain_input x B). With `grad`, accumulates dL/dθ of the head (prototypes only when
/// `train_prototypes`) and writes dL/dw into `ws.d_gate`. On non-finite data nothing is
/// accumulated, `loss` is NaN and `status` names the input.
template <class S>
ContrastiveLoss contrastive_loss(const ContrastiveHead<S>& h, ContrastiveWorkspace<S>& ws,
                                 const ConstMatrixRef<S>& gate_weights,
                                 const ConstMatrixRef<S>& terrain_input,
                                 const ContrastiveOptions& o,
                                 ContrastiveHeadGrad<S>* grad) noexcept {
  const Index B = gate_weights.cols();
  const Index K = h.n_prototypes();
  CMOE_ASSERT(terrain_input.cols() == B, "contrastive_loss: batch sizes differ");
  CMOE_ASSERT(gate_weights.rows() == h.gate_projector.n_in(), "contrastive_loss: gate size");
  CMOE_ASSERT(terrain_input.rows() == h.terrain_projector.n_in(), "contrastive_loss: terrain size");
  ContrastiveLoss out;
  auto fail = [&out](const char* what) {
    out.loss = std::numeric_limits<double>::quiet_NaN();
    out.status =
        make_error(ErrorCode::NonFinite, what, "finite values", "NaN or Inf", "contrastive loss");
    return out;
  };
  if (!gate_weights.allFinite()) return fail("gate_weights");
  if (!terrain_input.allFinite()) return fail("terrain_input");
  ws.batch = B;
  auto g_z = ws.g_z.leftCols(B);
  auto e_z = ws.e_z.leftCols(B);
  l2_normalize<S>(forward(h.gate_projector, ws.gate_projector, gate_weights), g_z);
  l2_normalize<S>(forward(h.terrain_projector, ws.terrain_projector, terrain_input), e_z);
  if (!g_z.allFinite() || !e_z.allFinite()) return fail("projections");
  auto s_g = ws.s_g.leftCols(B);
  auto s_e = ws.s_e.leftCols(B);
  s_g.noalias() = h.prototypes * g_z;
  s_e.noalias() = h.prototypes * e_z;
  out.assignment_gate = sinkhorn<S>(s_g, ws.q_g.leftCols(B), ws.sinkhorn, o.sinkhorn);
  out.assignment_terrain = sinkhorn<S>(s_e, ws.q_e.leftCols(B), ws.sinkhorn, o.sinkhorn);
  if (!out.assignment_gate.finite_input || !out.assignment_terrain.finite_input)
    return fail("prototypes");
  const S inv_tau = static_cast<S>(1.0 / o.temperature);
  auto lp_g = ws.logp_g.leftCols(B);
  auto lp_e = ws.logp_e.leftCols(B);
  lp_g = s_g * inv_tau;
  lp_e = s_e * inv_tau;
  log_softmax<S>(lp_g, lp_g);
  log_softmax<S>(lp_e, lp_e);
  const auto q_g = ws.q_g.leftCols(B);
  const auto q_e = ws.q_e.leftCols(B);
  const double c = o.reduction == SwavReduction::MeanOverSamplesAndPrototypes
                       ? 0.5 / (static_cast<double>(B) * static_cast<double>(K))
                       : 0.5 / static_cast<double>(B);
  const double sum = (q_g.array() * lp_e.array()).template cast<double>().sum() +
                     (q_e.array() * lp_g.array()).template cast<double>().sum();
  out.loss = -c * sum;
  if (grad == nullptr) return out;

  const S cs = static_cast<S>(c);
  auto d_logp = ws.d_logp.leftCols(B);
  auto d_s = ws.d_s.leftCols(B);
  auto d_z = ws.d_z.leftCols(B);
  auto d_u = ws.d_u.leftCols(B);
  // gate branch: dL/dlog p_g = -c q_e
  d_logp = -cs * q_e;
  log_softmax_backward<S>(lp_g, d_logp, d_s);
  d_s *= inv_tau;
  if (o.train_prototypes) grad->prototypes.noalias() += d_s * g_z.transpose();
  d_z.noalias() = h.prototypes.transpose() * d_s;
  l2_normalize_backward<S>(output(ws.gate_projector), g_z, d_z, d_u);
  backward(h.gate_projector, ws.gate_projector, d_u, grad->gate_projector, ws.d_gate.leftCols(B));
  // terrain branch: dL/dlog p_e = -c q_g
  d_logp = -cs * q_g;
  log_softmax_backward<S>(lp_e, d_logp, d_s);
  d_s *= inv_tau;
  if (o.train_prototypes) grad->prototypes.noalias() += d_s * e_z.transpose();
  d_z.noalias() = h.prototypes.transpose() * d_s;
  l2_normalize_backward<S>(output(ws.terrain_projector), e_z, d_z, d_u);
  backward(h.terrain_projector, ws.terrain_projector, d_u, grad->terrain_projector);
  return out;
}

}  // namespace cmoe
