// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The terrain estimator of CMoE, a deterministic autoencoder of the elevation map e_t
/// (77 = 11 x 7 heights):
///
///     z_E = fc_mu(encoder(e_t))        77 -> 128 -> 64 -> 32 (ELU after every layer) -> 16
///     ê   = decoder(z_E)               16 -> 32 -> 64 -> 128 -> 77, linear output
///     L_AE = MSE(ê, target)
///
/// The authors' code reconstructs its own (noisy) input; the paper says the target is the
/// ground-truth map. `terrain_estimator_loss` takes the target as an argument, so either is a
/// call away (`AeTarget` names the two for configs). The authors' module also holds an unused
/// `fc_var` head; it is kept here so that a state_dict round-trips, and it receives no gradient.

#include "cmoe/core/config.hpp"
#include "cmoe/core/rng.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/nn/linear.hpp"
#include "cmoe/nn/mlp.hpp"
#include "cmoe/nn/mse.hpp"

#include <string>  // string
#include <vector>  // vector

namespace cmoe {

/// Sizes of a terrain estimator; the defaults are the authors' (terrain_estimator.py).
struct TerrainEstimatorConfig {
  Index n_input = 77;
  std::vector<Index> encoder_hidden = {128, 64, 32};
  Index n_latent = 16;
  std::vector<Index> decoder_hidden = {32, 64, 128};
  Activation activation = Activation::ELU;

  bool operator==(const TerrainEstimatorConfig& o) const {
    return n_input == o.n_input && encoder_hidden == o.encoder_hidden && n_latent == o.n_latent &&
           decoder_hidden == o.decoder_hidden && activation == o.activation;
  }
};

inline Status validate(const TerrainEstimatorConfig& c) {
  if (c.encoder_hidden.empty())
    return make_error(ErrorCode::InvalidArgument, "encoder_hidden", "at least one layer", "none");
  std::vector<Index> enc = {c.n_input};
  enc.insert(enc.end(), c.encoder_hidden.begin(), c.encoder_hidden.end());
  enc.push_back(c.n_latent);
  if (Status s = validate_mlp_dims(enc); !s) return s;
  std::vector<Index> dec = {c.n_latent};
  dec.insert(dec.end(), c.decoder_hidden.begin(), c.decoder_hidden.end());
  dec.push_back(c.n_input);
  return validate_mlp_dims(dec);
}

/// What the terrain autoencoder reconstructs.
enum class AeTarget {
  Input,        ///< its own (noisy) input, as the authors' code does (default)
  GroundTruth,  ///< the noise-free map, as the paper describes
};

/// Parameters of the terrain autoencoder.
template <class S>
struct TerrainEstimator {
  using Scalar = S;

  Mlp<S> encoder;    ///< n_input -> encoder_hidden..., activation after every layer
  Linear<S> fc_mu;   ///< latent head (n_latent x h)
  Linear<S> fc_var;  ///< unused head of the authors' module (n_latent x h)
  Mlp<S> decoder;    ///< n_latent -> decoder_hidden... -> n_input, linear output

  TerrainEstimator() = default;
  explicit TerrainEstimator(const TerrainEstimatorConfig& c) {
    CMOE_ASSERT(validate(c).ok(), "TerrainEstimator: invalid config");
    std::vector<Index> enc = {c.n_input};
    enc.insert(enc.end(), c.encoder_hidden.begin(), c.encoder_hidden.end());
    encoder = Mlp<S>(enc, c.activation, c.activation);
    fc_mu = Linear<S>(c.encoder_hidden.back(), c.n_latent);
    fc_var = Linear<S>(c.encoder_hidden.back(), c.n_latent);
    std::vector<Index> dec = {c.n_latent};
    dec.insert(dec.end(), c.decoder_hidden.begin(), c.decoder_hidden.end());
    dec.push_back(c.n_input);
    decoder = Mlp<S>(dec, c.activation, Activation::Identity);
  }

  Index n_input() const noexcept { return encoder.n_in(); }
  Index n_latent() const noexcept { return fc_mu.n_out(); }

  TerrainEstimatorConfig config() const {
    TerrainEstimatorConfig c;
    const auto enc = encoder.dims();
    c.n_input = enc.front();
    c.encoder_hidden.assign(enc.begin() + 1, enc.end());
    c.n_latent = n_latent();
    const auto dec = decoder.dims();
    c.decoder_hidden.assign(dec.begin() + 1, dec.end() - 1);
    c.activation = encoder.hidden;
    return c;
  }

  template <class Self, class F>
  static void visit(Self& self, const std::string& prefix, F&& f) {
    Mlp<S>::visit(self.encoder, prefix + "encoder.", f);
    Linear<S>::visit(self.fc_mu, prefix + "fc_mu.", f);
    Linear<S>::visit(self.fc_var, prefix + "fc_var.", f);
    Mlp<S>::visit(self.decoder, prefix + "decoder.", f);
  }
};

template <class S>
TerrainEstimator<S> make_terrain_estimator(const TerrainEstimatorConfig& c, Rng& rng) {
  TerrainEstimator<S> m(c);
  for (auto* mlp : {&m.encoder, &m.decoder})
    for (auto& l : mlp->layers) init_default(l, rng);
  init_default(m.fc_mu, rng);
  init_default(m.fc_var, rng);
  return m;
}

template <class S>
struct TerrainEstimatorGrad {
  using Scalar = S;
  MlpGrad<S> encoder;
  LinearGrad<S> fc_mu, fc_var;
  MlpGrad<S> decoder;

  TerrainEstimatorGrad() = default;
  explicit TerrainEstimatorGrad(const TerrainEstimator<S>& m)
      : encoder(m.encoder), fc_mu(m.fc_mu), fc_var(m.fc_var), decoder(m.decoder) {}

  template <class Self, class F>
  static void visit(Self& self, const std::string& prefix, F&& f) {
    MlpGrad<S>::visit(self.encoder, prefix + "encoder.", f);
    LinearGrad<S>::visit(self.fc_mu, prefix + "fc_mu.", f);
    LinearGrad<S>::visit(self.fc_var, prefix + "fc_var.", f);
    MlpGrad<S>::visit(self.decoder, prefix + "decoder.", f);
  }
};

template <class S>
TerrainEstimatorGrad<S> make_grad(const TerrainEstimator<S>& m) {
  return TerrainEstimatorGrad<S>(m);
}

template <class S>
struct TerrainEstimatorWorkspace {
  Index max_batch = 0;
  Index batch = 0;
  MlpWorkspace<S> encoder;
  Matrix<S> latent;  ///< z_E (n_latent x max_batch)
  // training only
  MlpWorkspace<S> decoder;
  Matrix<S> d_out;     ///< dL/dê (n_input x max_batch)
  Matrix<S> d_latent;  ///< dL/dz_E
  Matrix<S> d_h;       ///< dL/dh
};

template <class S>
TerrainEstimatorWorkspace<S> make_workspace(const TerrainEstimator<S>& m, Index max_batch,
                                            bool training = true) {
  TerrainEstimatorWorkspace<S> ws;
  ws.max_batch = max_batch;
  ws.encoder = make_workspace(m.encoder, max_batch);
  ws.latent = Matrix<S>::Zero(m.n_latent(), max_batch);
  if (training) {
    ws.decoder = make_workspace(m.decoder, max_batch);
    ws.d_out = Matrix<S>::Zero(m.n_input(), max_batch);
    ws.d_latent = Matrix<S>::Zero(m.n_latent(), max_batch);
    ws.d_h = Matrix<S>::Zero(m.fc_mu.n_in(), max_batch);
  }
  return ws;
}

/// Inference: z_E of the maps (n_input x B), stored in `ws.latent`. Allocation-free at batch 1.
template <class S>
CMOE_REALTIME void encode(const TerrainEstimator<S>& m, TerrainEstimatorWorkspace<S>& ws,
                          const ConstMatrixRef<S>& heights) noexcept {
  const Index B = heights.cols();
  ws.batch = B;
  const auto h = forward(m.encoder, ws.encoder, heights);
  forward(m.fc_mu, h, ws.latent.leftCols(B));
}

/// L_AE = MSE(decoder(z_E(heights)), target) on a batch (n_input x B each); accumulates the
/// gradient into `grad` when it is not null.
template <class S>
double terrain_estimator_loss(const TerrainEstimator<S>& m, TerrainEstimatorWorkspace<S>& ws,
                              const ConstMatrixRef<S>& heights, const ConstMatrixRef<S>& target,
                              TerrainEstimatorGrad<S>* grad) noexcept {
  const Index B = heights.cols();
  CMOE_ASSERT(ws.d_out.cols() == ws.max_batch && ws.d_out.rows() > 0,
              "terrain_estimator_loss: workspace made without training buffers");
  CMOE_ASSERT(target.rows() == m.n_input() && target.cols() == B, "target shape");
  encode(m, ws, heights);
  const auto out = forward(m.decoder, ws.decoder, ws.latent.leftCols(B));
  const double loss = mse<S>(out, target);
  if (grad == nullptr) return loss;
  mse_backward<S>(out, target, ws.d_out.leftCols(B));
  backward(m.decoder, ws.decoder, ws.d_out.leftCols(B), grad->decoder, ws.d_latent.leftCols(B));
  backward(m.fc_mu, output(ws.encoder), ws.d_latent.leftCols(B), grad->fc_mu, ws.d_h.leftCols(B));
  backward(m.encoder, ws.encoder, ws.d_h.leftCols(B), grad->encoder);
  return loss;
}

}  // namespace cmoe
