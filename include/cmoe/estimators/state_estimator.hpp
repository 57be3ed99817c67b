// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The context-state estimator (β-VAE) of CMoE: from the proprioceptive history o^H_t
/// (10 frames x 45 = 450) it estimates the body velocity v̂ (3) and a latent z_H (16).
///
///     h      = encoder(o^H)                  450 -> 128 -> 64 -> 32, ELU after every layer
///     mu     = fc_mu(h)       (16)           log_var = fc_var(h)  (16)     v̂ = fc_explicit(h) (3)
///     z      = mu + eps * exp(log_var / 2)   training; z = mu at inference
///     ô_t+1  = decoder([z, v̂])               19 -> 32 -> 64 -> 128 -> 45, linear output
///
///     L_CS = MSE(v̂, v) + MSE(ô_t+1, o_t+1) + β KL,
///     KL   = mean over the batch of -1/2 sum_d (1 + log_var - mu^2 - exp(log_var)),  β = 0.005
///
/// MSEs are means over every element (`F.mse_loss`). The decoder's gradient reaches v̂, so the
/// reconstruction also trains fc_explicit, as in the authors' code. The reparameterisation noise
/// eps is Gaussian by default; the authors' code draws it from U[0, 1) (`torch.rand_like`),
/// available as `ReparamNoise::Uniform`. The noise is an input of the loss, so a caller can
/// reproduce a run exactly; `draw_reparam_noise` fills it from an Rng.
///
/// state_dict names follow the authors' module: encoder.{0,2,4}, fc_mu, fc_var, fc_explicit,
/// decoder.{0,2,4,6}.

#include "cmoe/core/config.hpp"
#include "cmoe/core/rng.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/nn/linear.hpp"
#include "cmoe/nn/mlp.hpp"
#include "cmoe/nn/mse.hpp"

#include <cmath>   // exp
#include <string>  // string
#include <vector>  // vector

namespace cmoe {

/// Sizes of a state estimator; the defaults are the authors' (state_estimator.py).
struct StateEstimatorConfig {
  Index n_input = 450;  ///< history length x frame size
  std::vector<Index> encoder_hidden = {128, 64, 32};
  Index n_latent = 16;   ///< z_H
  Index n_velocity = 3;  ///< v̂ ("explicit")
  std::vector<Index> decoder_hidden = {32, 64, 128};
  Index n_target = 45;  ///< reconstructed next-step observation
  Activation activation = Activation::ELU;

  bool operator==(const StateEstimatorConfig& o) const {
    return n_input == o.n_input && encoder_hidden == o.encoder_hidden && n_latent == o.n_latent &&
           n_velocity == o.n_velocity && decoder_hidden == o.decoder_hidden &&
           n_target == o.n_target && activation == o.activation;
  }
};

/// Checks every size (each in [1, 2^24], at least one encoder layer).
inline Status validate(const StateEstimatorConfig& c) {
  if (c.encoder_hidden.empty())
    return make_error(ErrorCode::InvalidArgument, "encoder_hidden", "at least one layer", "none");
  std::vector<Index> enc = {c.n_input};
  enc.insert(enc.end(), c.encoder_hidden.begin(), c.encoder_hidden.end());
  if (Status s = validate_mlp_dims(enc); !s) return s;
  std::vector<Index> dec = {c.n_latent + c.n_velocity};
  dec.insert(dec.end(), c.decoder_hidden.begin(), c.decoder_hidden.end());
  dec.push_back(c.n_target);
  if (Status s = validate_mlp_dims(dec); !s) return s;
  if (c.n_latent < 1 || c.n_velocity < 1)
    return make_error(ErrorCode::OutOfRange, "n_latent", ">= 1", std::to_string(c.n_latent));
  return {};
}

/// How the reparameterisation noise is drawn.
enum class ReparamNoise {
  Gaussian,  ///< eps ~ N(0, 1), the β-VAE of the paper (default)
  Uniform,   ///< eps ~ U[0, 1), what the authors' code does (torch.rand_like)
};

/// Parameters of the β-VAE state estimator.
template <class S>
struct StateEstimator {
  using Scalar = S;

  Mlp<S> encoder;         ///< n_input -> encoder_hidden..., activation after every layer
  Linear<S> fc_mu;        ///< (n_latent x h)
  Linear<S> fc_var;       ///< log-variance head (n_latent x h)
  Linear<S> fc_explicit;  ///< velocity head (n_velocity x h)
  Mlp<S> decoder;         ///< [z, v̂] -> decoder_hidden... -> n_target, linear output

  StateEstimator() = default;
  /// Zero parameters of the given sizes (see `validate(StateEstimatorConfig)`).
  explicit StateEstimator(const StateEstimatorConfig& c) {
    CMOE_ASSERT(validate(c).ok(), "StateEstimator: invalid config");
    std::vector<Index> enc = {c.n_input};
    enc.insert(enc.end(), c.encoder_hidden.begin(), c.encoder_hidden.end());
    encoder = Mlp<S>(enc, c.activation, c.activation);
    const Index h = c.encoder_hidden.back();
    fc_mu = Linear<S>(h, c.n_latent);
    fc_var = Linear<S>(h, c.n_latent);
    fc_explicit = Linear<S>(h, c.n_velocity);
    std::vector<Index> dec = {c.n_latent + c.n_velocity};
    dec.insert(dec.end(), c.decoder_hidden.begin(), c.decoder_hidden.end());
    dec.push_back(c.n_target);
    decoder = Mlp<S>(dec, c.activation, Activation::Identity);
  }

  Index n_input() const noexcept { return encoder.n_in(); }
  Index n_latent() const noexcept { return fc_mu.n_out(); }
  Index n_velocity() const noexcept { return fc_explicit.n_out(); }
  Index n_target() const noexcept { return decoder.n_out(); }

  /// The sizes this estimator was built with.
  StateEstimatorConfig config() const {
    StateEstimatorConfig c;
    const auto enc = encoder.dims();
    c.n_input = enc.front();
    c.encoder_hidden.assign(enc.begin() + 1, enc.end());
    c.n_latent = n_latent();
    c.n_velocity = n_velocity();
    const auto dec = decoder.dims();
    c.decoder_hidden.assign(dec.begin() + 1, dec.end() - 1);
    c.n_target = n_target();
    c.activation = encoder.hidden;
    return c;
  }

  template <class Self, class F>
  static void visit(Self& self, const std::string& prefix, F&& f) {
    Mlp<S>::visit(self.encoder, prefix + "encoder.", f);
    Linear<S>::visit(self.fc_mu, prefix + "fc_mu.", f);
    Linear<S>::visit(self.fc_var, prefix + "fc_var.", f);
    Linear<S>::visit(self.fc_explicit, prefix + "fc_explicit.", f);
    Mlp<S>::visit(self.decoder, prefix + "decoder.", f);
  }
};

/// PyTorch's default initialisation of every layer.
template <class S>
StateEstimator<S> make_state_estimator(const StateEstimatorConfig& c, Rng& rng) {
  StateEstimator<S> m(c);
  for (auto* mlp : {&m.encoder, &m.decoder})
    for (auto& l : mlp->layers) init_default(l, rng);
  for (auto* l : {&m.fc_mu, &m.fc_var, &m.fc_explicit}) init_default(*l, rng);
  return m;
}

/// Gradient of a `StateEstimator`, shaped like it.
template <class S>
struct StateEstimatorGrad {
  using Scalar = S;
  MlpGrad<S> encoder;
  LinearGrad<S> fc_mu, fc_var, fc_explicit;
  MlpGrad<S> decoder;

  StateEstimatorGrad() = default;
  explicit StateEstimatorGrad(const StateEstimator<S>& m)
      : encoder(m.encoder),
        fc_mu(m.fc_mu),
        fc_var(m.fc_var),
        fc_explicit(m.fc_explicit),
        decoder(m.decoder) {}

  template <class Self, class F>
  static void visit(Self& self, const std::string& prefix, F&& f) {
    MlpGrad<S>::visit(self.encoder, prefix + "encoder.", f);
    LinearGrad<S>::visit(self.fc_mu, prefix + "fc_mu.", f);
    LinearGrad<S>::visit(self.fc_var, prefix + "fc_var.", f);
    LinearGrad<S>::visit(self.fc_explicit, prefix + "fc_explicit.", f);
    MlpGrad<S>::visit(self.decoder, prefix + "decoder.", f);
  }
};

template <class S>
StateEstimatorGrad<S> make_grad(const StateEstimator<S>& m) {
  return StateEstimatorGrad<S>(m);
}

/// Buffers of one state estimator for batches of up to `max_batch` columns.
template <class S>
struct StateEstimatorWorkspace {
  Index max_batch = 0;
  Index batch = 0;
  MlpWorkspace<S> encoder;  ///< encoder activations; its output is h
  Matrix<S> mu;             ///< (n_latent x max_batch): z_H at inference
  Matrix<S> log_var;        ///< (n_latent x max_batch)
  Matrix<S> velocity;       ///< v̂ (n_velocity x max_batch)
  // training only (sized when `training` is requested)
  MlpWorkspace<S> decoder;                ///< decoder activations
  Matrix<S> dec_in;                       ///< [z, v̂] ((n_latent + n_velocity) x max_batch)
  Matrix<S> d_out;                        ///< dL/dô (n_target x max_batch)
  Matrix<S> d_dec_in;                     ///< dL/d[z, v̂]
  Matrix<S> d_mu, d_log_var, d_velocity;  ///< head gradients
  Matrix<S> d_h;                          ///< dL/dh (h x max_batch)
  Matrix<S> scratch_h;                    ///< (h x max_batch)
};

/// Allocates the workspace; `training` adds the decoder and gradient buffers.
template <class S>
StateEstimatorWorkspace<S> make_workspace(const StateEstimator<S>& m, Index max_batch,
                                          bool training = true) {
  StateEstimatorWorkspace<S> ws;
  ws.max_batch = max_batch;
  ws.encoder = make_workspace(m.encoder, max_batch);
  ws.mu = Matrix<S>::Zero(m.n_latent(), max_batch);
  ws.log_var = Matrix<S>::Zero(m.n_latent(), max_batch);
  ws.velocity = Matrix<S>::Zero(m.n_velocity(), max_batch);
  if (training) {
    const Index h = m.fc_mu.n_in();
    ws.decoder = make_workspace(m.decoder, max_batch);
    ws.dec_in = Matrix<S>::Zero(m.decoder.n_in(), max_batch);
    ws.d_out = Matrix<S>::Zero(m.n_target(), max_batch);
    ws.d_dec_in = Matrix<S>::Zero(m.decoder.n_in(), max_batch);
    ws.d_mu = Matrix<S>::Zero(m.n_latent(), max_batch);
    ws.d_log_var = Matrix<S>::Zero(m.n_latent(), max_batch);
    ws.d_velocity = Matrix<S>::Zero(m.n_velocity(), max_batch);
    ws.d_h = Matrix<S>::Zero(h, max_batch);
    ws.scratch_h = Matrix<S>::Zero(h, max_batch);
  }
  return ws;
}

/// Inference: runs the encoder and the three heads on the history (n_input x B). The results
/// are stored in `ws.mu` (z_H at inference), `ws.log_var` and `ws.velocity` (v̂).
/// Allocation-free at batch 1.
template <class S>
CMOE_REALTIME void encode(const StateEstimator<S>& m, StateEstimatorWorkspace<S>& ws,
                          const ConstMatrixRef<S>& history) noexcept {
  const Index B = history.cols();
  ws.batch = B;
  const auto h = forward(m.encoder, ws.encoder, history);
  forward(m.fc_mu, h, ws.mu.leftCols(B));
  forward(m.fc_var, h, ws.log_var.leftCols(B));
  forward(m.fc_explicit, h, ws.velocity.leftCols(B));
}

/// Fills `eps` with reparameterisation noise of the chosen kind.
template <class S>
void draw_reparam_noise(Rng& rng, ReparamNoise kind, MatrixRef<S> eps) noexcept {
  if (kind == ReparamNoise::Gaussian) {
    fill_normal(rng, eps);
  } else {
    fill_uniform(rng, eps, 0.0, 1.0);
  }
}

/// The terms of L_CS for one batch.
struct StateEstimatorLoss {
  double total = 0;           ///< velocity + reconstruction + β kld
  double velocity = 0;        ///< MSE(v̂, v)
  double reconstruction = 0;  ///< MSE(ô_t+1, o_t+1)
  double kld = 0;             ///< batch-mean KL to N(0, I)
};

/// L_CS on a batch: history (n_input x B), velocity target (n_velocity x B), next-observation
/// target (n_target x B) and the reparameterisation noise eps (n_latent x B). When `grad` is
/// not null, dL_CS/dθ is accumulated into it. The only allocations are the blocking buffers
/// of Eigen's matrix products for B > 1.
template <class S>
StateEstimatorLoss state_estimator_loss(const StateEstimator<S>& m, StateEstimatorWorkspace<S>& ws,
                                        const ConstMatrixRef<S>& history,
                                        const ConstMatrixRef<S>& velocity_target,
                                        const ConstMatrixRef<S>& next_target,
                                        const ConstMatrixRef<S>& eps, double beta,
                                        StateEstimatorGrad<S>* grad) noexcept {
  const Index B = history.cols();
  const Index nz = m.n_latent(), nv = m.n_velocity();
  CMOE_ASSERT(ws.dec_in.cols() == ws.max_batch && ws.dec_in.rows() > 0,
              "state_estimator_loss: workspace made without training buffers");
  CMOE_ASSERT(velocity_target.rows() == nv && velocity_target.cols() == B, "velocity target");
  CMOE_ASSERT(next_target.rows() == m.n_target() && next_target.cols() == B, "next target");
  CMOE_ASSERT(eps.rows() == nz && eps.cols() == B, "eps shape");

  encode(m, ws, history);
  auto mu = ws.mu.leftCols(B);
  auto lv = ws.log_var.leftCols(B);
  auto vel = ws.velocity.leftCols(B);
  // z = mu + eps * exp(lv / 2); decoder input [z, v̂]
  ws.dec_in.topRows(nz).leftCols(B) =
      (mu.array() + eps.array() * (S(0.5) * lv.array()).exp()).matrix();
  ws.dec_in.bottomRows(nv).leftCols(B) = vel;
  const auto out = forward(m.decoder, ws.decoder, ws.dec_in.leftCols(B));

  StateEstimatorLoss loss;
  loss.velocity = mse<S>(vel, velocity_target);
  loss.reconstruction = mse<S>(out, next_target);
  const auto kl_terms =
      (S(1) + lv.array() - mu.array().square() - lv.array().exp()).template cast<double>();
  loss.kld = -0.5 * kl_terms.sum() / static_cast<double>(B);
  loss.total = loss.velocity + loss.reconstruction + beta * loss.kld;
  if (grad == nullptr) return loss;

  // reconstruction -> decoder -> [dz, dv̂]
  mse_backward<S>(out, next_target, ws.d_out.leftCols(B));
  backward(m.decoder, ws.decoder, ws.d_out.leftCols(B), grad->decoder, ws.d_dec_in.leftCols(B));
  const auto dz = ws.d_dec_in.topRows(nz).leftCols(B);
  // velocity MSE plus the decoder's share
  mse_backward<S>(vel, velocity_target, ws.d_velocity.leftCols(B));
  ws.d_velocity.leftCols(B) += ws.d_dec_in.bottomRows(nv).leftCols(B);
  // KL: dKL/dmu = mu / B, dKL/dlv = -(1 - exp(lv)) / (2 B); z: dz/dmu = 1, dz/dlv = eps exp(lv/2)/2
  const S kb = static_cast<S>(beta) / static_cast<S>(B);
  ws.d_mu.leftCols(B) = dz + kb * mu;
  ws.d_log_var.leftCols(B) = (dz.array() * eps.array() * S(0.5) * (S(0.5) * lv.array()).exp() -
                              S(0.5) * kb * (S(1) - lv.array().exp()))
                                 .matrix();
  // heads -> h -> encoder
  const auto h = output(ws.encoder);
  auto dh = ws.d_h.leftCols(B);
  auto tmp = ws.scratch_h.leftCols(B);
  backward(m.fc_mu, h, ws.d_mu.leftCols(B), grad->fc_mu, dh);
  backward(m.fc_var, h, ws.d_log_var.leftCols(B), grad->fc_var, tmp);
  dh += tmp;
  backward(m.fc_explicit, h, ws.d_velocity.leftCols(B), grad->fc_explicit, tmp);
  dh += tmp;
  backward(m.encoder, ws.encoder, dh, grad->encoder);
  return loss;
}

}  // namespace cmoe
