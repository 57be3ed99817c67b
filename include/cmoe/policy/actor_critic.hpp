// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The CMoE actor-critic and the paper's two baselines.
///
///   CMoE (the authors' CMoEActorCritic):
///     v̂, z_H  = state_estimator(history)            z_E = terrain_estimator(heights)
///     x       = [o_t, v̂, z_H, heights, z_E]          (157; estimator outputs are constants)
///     w       = softmax(gate(x))                     (5)  one gate for actor and critic
///     mu      = sum_i w_i actor_i(x)                 (12) experts 157 -> 512 -> 256 -> 128 -> 12
///     V       = sum_i w_i' critic_i(c)               (1)  critics 128 -> 512 -> 256 -> 128 -> 1,
///                                                         w' = w detached
///     pi(a|o) = Normal(mu, std)                      std: one vector (12), initialised to 1
///   Vanilla MoE: the same without the terrain estimator and the contrastive parts: x has no z_E
///     (141).
///   Base: one actor and one critic without gate, their widths chosen so that each has about the
///     parameters of the whole mixture (actor [1024, 768, 384] ~ 5 experts + gate, critic
///     [1024, 768, 320] ~ 5 critics).
///
/// The value uses the gate weights of the last `act` on the same batch, as the authors'
/// `evaluate` reuses the weights cached by `act`; only the surrogate (and the contrastive loss)
/// train the gate. The contrastive parts (gate_projector, terrain_projector, prototypes) are
/// part of the CMoE model so that its state_dict is complete; contrastive/ uses them.
///
/// state_dict names are the authors': state_estimator.*, terrain_estimator.*,
/// experts.{i}.actor.*, experts.{i}.critic.*, experts.{i}.std (each expert's unused std, kept
/// for round trips), gating_network.{0,2}.*, gate_projector.*, terrain_projector.*,
/// prototypes.weight, std. Base uses rsl_rl's ActorCritic names: actor.*, critic.*, std.

#include "cmoe/contrastive/swav_loss.hpp"
#include "cmoe/core/config.hpp"
#include "cmoe/core/rng.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/estimators/state_estimator.hpp"
#include "cmoe/estimators/terrain_estimator.hpp"
#include "cmoe/moe/gate.hpp"
#include "cmoe/moe/mixture.hpp"
#include "cmoe/nn/mlp.hpp"
#include "cmoe/nn/parameters.hpp"
#include "cmoe/policy/observation.hpp"

#include <string>  // string, to_string
#include <vector>  // vector

namespace cmoe {

/// Which network of the paper.
enum class PolicyVariant { CMoE, VanillaMoE, Base };

inline const char* to_string(PolicyVariant v) noexcept {
  switch (v) {
    case PolicyVariant::CMoE: return "cmoe";
    case PolicyVariant::VanillaMoE: return "vanilla_moe";
    case PolicyVariant::Base: return "base";
  }
  return "cmoe";
}

inline bool policy_variant_from_string(const std::string& s, PolicyVariant& out) noexcept {
  for (PolicyVariant v : {PolicyVariant::CMoE, PolicyVariant::VanillaMoE, PolicyVariant::Base}) {
    if (s == to_string(v)) {
      out = v;
      return true;
    }
  }
  return false;
}

/// Every size of an actor-critic. `official_config(variant)` gives the authors' values.
struct ActorCriticConfig {
  PolicyVariant variant = PolicyVariant::CMoE;
  ObservationConfig observation;
  StateEstimatorConfig state_estimator;
  TerrainEstimatorConfig terrain_estimator;  ///< unused by Vanilla MoE
  Index n_experts = 5;                       ///< 1 for Base
  std::vector<Index> gate_hidden = {128};
  std::vector<Index> actor_hidden = {512, 256, 128};
  std::vector<Index> critic_hidden = {512, 256, 128};
  std::vector<Index> gate_projector_hidden = {128, 64};     ///< CMoE only
  std::vector<Index> terrain_projector_hidden = {128, 64};  ///< CMoE only
  Index n_embedding = 16;   ///< projector output and prototype size (CMoE)
  Index n_prototypes = 32;  ///< CMoE
  double init_std = 1.0;
  Activation activation = Activation::ELU;

  bool has_terrain_estimator() const noexcept { return variant != PolicyVariant::VanillaMoE; }
  bool has_gate() const noexcept { return variant != PolicyVariant::Base; }
  bool has_contrastive() const noexcept { return variant == PolicyVariant::CMoE; }
};

/// The authors' sizes for a variant (Base: widened single actor and critic, see the file comment).
inline ActorCriticConfig official_config(PolicyVariant variant = PolicyVariant::CMoE) {
  ActorCriticConfig c;
  c.variant = variant;
  if (variant == PolicyVariant::Base) {
    c.n_experts = 1;
    c.actor_hidden = {1024, 768, 384};
    c.critic_hidden = {1024, 768, 320};
  }
  return c;
}

/// The observation layout of a config.
inline ObservationLayout layout_of(const ActorCriticConfig& c) {
  return make_observation_layout(c.observation);
}

/// Size of the policy (actor and gate) input.
inline Index policy_input_size(const ActorCriticConfig& c) {
  const ObservationLayout L = layout_of(c);
  return L.frame_size + c.state_estimator.n_velocity + c.state_estimator.n_latent + L.n_heights +
         (c.has_terrain_estimator() ? c.terrain_estimator.n_latent : 0);
}

/// Checks the sizes and that the parts fit together (estimator inputs and targets match the
/// observation layout, Base has one expert).
inline Status validate(const ActorCriticConfig& c) {
  if (Status s = validate(c.observation); !s) return s;
  if (Status s = validate(c.state_estimator); !s) return s;
  const ObservationLayout L = layout_of(c);
  auto mismatch = [](const char* path, Index want, Index got, const char* why) {
    return make_error(ErrorCode::InvalidArgument, path, std::to_string(want), std::to_string(got),
                      why);
  };
  if (c.state_estimator.n_input != L.history_size)
    return mismatch("state_estimator/n_input", L.history_size, c.state_estimator.n_input,
                    "history x frame size");
  if (c.state_estimator.n_target != L.next_target_size)
    return mismatch("state_estimator/n_target", L.next_target_size, c.state_estimator.n_target,
                    "the next-observation target slice of the critic observation");
  if (c.state_estimator.n_velocity != 3)
    return mismatch("state_estimator/n_velocity", 3, c.state_estimator.n_velocity,
                    "the critic observation holds a 3-d velocity");
  if (c.has_terrain_estimator()) {
    if (Status s = validate(c.terrain_estimator); !s) return s;
    if (c.terrain_estimator.n_input != L.n_heights)
      return mismatch("terrain_estimator/n_input", L.n_heights, c.terrain_estimator.n_input,
                      "the number of heights");
  }
  if (c.variant == PolicyVariant::Base && c.n_experts != 1)
    return mismatch("n_experts", 1, c.n_experts, "Base has a single actor-critic");
  if (c.n_experts < 1 || c.n_experts > 256)
    return make_error(ErrorCode::OutOfRange, "n_experts", "in [1, 256]",
                      std::to_string(c.n_experts));
  const Index n_in = policy_input_size(c);
  auto dims_ok = [](Index in, const std::vector<Index>& hidden, Index out) {
    std::vector<Index> d = {in};
    d.insert(d.end(), hidden.begin(), hidden.end());
    d.push_back(out);
    return validate_mlp_dims(d);
  };
  if (Status s = dims_ok(n_in, c.actor_hidden, c.observation.n_actions); !s) return s;
  if (Status s = dims_ok(L.critic_size, c.critic_hidden, 1); !s) return s;
  if (c.has_gate())
    if (Status s = dims_ok(n_in, c.gate_hidden, c.n_experts); !s) return s;
  if (c.has_contrastive()) {
    if (Status s = dims_ok(c.n_experts, c.gate_projector_hidden, c.n_embedding); !s) return s;
    if (Status s = dims_ok(L.n_heights + c.terrain_estimator.n_latent, c.terrain_projector_hidden,
                           c.n_embedding);
        !s)
      return s;
    if (c.n_prototypes < 1 || c.n_prototypes > 65536)
      return make_error(ErrorCode::OutOfRange, "n_prototypes", "in [1, 65536]",
                        std::to_string(c.n_prototypes));
  }
  if (!(c.init_std > 0.0))
    return make_error(ErrorCode::OutOfRange, "init_std", "> 0", std::to_string(c.init_std));
  return {};
}

namespace detail {
inline std::vector<Index> join_dims(Index in, const std::vector<Index>& hidden, Index out) {
  std::vector<Index> d = {in};
  d.insert(d.end(), hidden.begin(), hidden.end());
  d.push_back(out);
  return d;
}

// One visit for the model and its gradient: both have the same member names.
template <class Self, class F>
void visit_actor_critic(Self& self, PolicyVariant variant, const std::string& prefix, F&& f) {
  visit_tensors(self.state_estimator, prefix + "state_estimator.", f);
  if (variant != PolicyVariant::VanillaMoE)
    visit_tensors(self.terrain_estimator, prefix + "terrain_estimator.", f);
  if (variant == PolicyVariant::Base) {
    visit_tensors(self.actors.experts[0], prefix + "actor.", f);
    visit_tensors(self.critics.experts[0], prefix + "critic.", f);
    f(prefix + "std", self.std);
    return;
  }
  for (std::size_t i = 0; i < self.actors.experts.size(); ++i) {
    const std::string e = prefix + "experts." + std::to_string(i) + ".";
    visit_tensors(self.actors.experts[i], e + "actor.", f);
    visit_tensors(self.critics.experts[i], e + "critic.", f);
    f(e + "std", self.expert_std[i]);
  }
  visit_tensors(self.gate, prefix + "gating_network.", f);
  if (variant == PolicyVariant::CMoE) visit_tensors(self.contrastive, prefix, f);
  f(prefix + "std", self.std);
}
}  // namespace detail

/// Parameters of a CMoE, Vanilla MoE or Base actor-critic.
template <class S>
struct ActorCritic {
  using Scalar = S;

  ActorCriticConfig config;
  StateEstimator<S> state_estimator;
  TerrainEstimator<S> terrain_estimator;  ///< empty for Vanilla MoE
  Gate<S> gate;                           ///< empty for Base
  MixtureOfExperts<S> actors;             ///< the experts' actors (Base: the actor)
  MixtureOfExperts<S> critics;            ///< the experts' critics (Base: the critic)
  std::vector<Vector<S>> expert_std;      ///< each expert's unused std (n_actions); not Base
  ContrastiveHead<S> contrastive;         ///< CMoE: projectors and prototypes; empty otherwise
  Vector<S> std;                          ///< action standard deviation (n_actions)

  ActorCritic() = default;
  /// Zero parameters (std = init_std) of a validated config.
  explicit ActorCritic(const ActorCriticConfig& c) : config(c) {
    CMOE_ASSERT(validate(c).ok(), "ActorCritic: invalid config");
    const ObservationLayout L = layout_of(c);
    const Index n_in = policy_input_size(c), n_act = c.observation.n_actions;
    state_estimator = StateEstimator<S>(c.state_estimator);
    if (c.has_terrain_estimator()) terrain_estimator = TerrainEstimator<S>(c.terrain_estimator);
    if (c.has_gate()) gate = Gate<S>(n_in, c.gate_hidden, c.n_experts, c.activation);
    for (Index i = 0; i < c.n_experts; ++i) {
      actors.experts.emplace_back(detail::join_dims(n_in, c.actor_hidden, n_act), c.activation);
      critics.experts.emplace_back(detail::join_dims(L.critic_size, c.critic_hidden, 1),
                                   c.activation);
      if (c.has_gate())
        expert_std.push_back(Vector<S>::Constant(n_act, static_cast<S>(c.init_std)));
    }
    if (c.has_contrastive())
      contrastive = ContrastiveHead<S>(c.n_experts, L.n_heights + c.terrain_estimator.n_latent,
                                       c.gate_projector_hidden, c.terrain_projector_hidden,
                                       c.n_embedding, c.n_prototypes, c.activation);
    std = Vector<S>::Constant(n_act, static_cast<S>(c.init_std));
  }

  Index n_actions() const noexcept { return config.observation.n_actions; }
  Index n_experts() const noexcept { return config.n_experts; }
  Index n_policy_input() const { return policy_input_size(config); }
  ObservationLayout layout() const { return layout_of(config); }

  template <class Self, class F>
  static void visit(Self& self, const std::string& prefix, F&& f) {
    detail::visit_actor_critic(self, self.config.variant, prefix, f);
  }
};

/// An actor-critic with PyTorch's default initialisation everywhere (nn.Linear, prototypes as
/// nn.Embedding: N(0, 1)) and std = init_std.
template <class S>
ActorCritic<S> make_actor_critic(const ActorCriticConfig& c, Rng& rng) {
  ActorCritic<S> m(c);
  auto init_mlp = [&rng](Mlp<S>& mlp) {
    for (auto& l : mlp.layers) init_default(l, rng);
  };
  m.state_estimator = make_state_estimator<S>(c.state_estimator, rng);
  if (c.has_terrain_estimator())
    m.terrain_estimator = make_terrain_estimator<S>(c.terrain_estimator, rng);
  for (auto& e : m.actors.experts) init_mlp(e);
  for (auto& e : m.critics.experts) init_mlp(e);
  if (c.has_gate()) init_mlp(m.gate.net);
  if (c.has_contrastive()) init_default(m.contrastive, rng);
  return m;
}

/// Gradient of an `ActorCritic`, shaped like it (same member names).
template <class S>
struct ActorCriticGrad {
  using Scalar = S;
  PolicyVariant variant = PolicyVariant::CMoE;
  StateEstimatorGrad<S> state_estimator;
  TerrainEstimatorGrad<S> terrain_estimator;
  GateGrad<S> gate;
  MixtureOfExpertsGrad<S> actors, critics;
  std::vector<Vector<S>> expert_std;
  ContrastiveHeadGrad<S> contrastive;
  Vector<S> std;

  ActorCriticGrad() = default;
  explicit ActorCriticGrad(const ActorCritic<S>& m)
      : variant(m.config.variant),
        state_estimator(m.state_estimator),
        terrain_estimator(m.terrain_estimator),
        gate(m.gate),
        actors(m.actors),
        critics(m.critics),
        contrastive(m.contrastive),
        std(Vector<S>::Zero(m.std.size())) {
    for (const auto& s : m.expert_std) expert_std.push_back(Vector<S>::Zero(s.size()));
  }

  template <class Self, class F>
  static void visit(Self& self, const std::string& prefix, F&& f) {
    detail::visit_actor_critic(self, self.variant, prefix, f);
  }
};

template <class S>
ActorCriticGrad<S> make_grad(const ActorCritic<S>& m) {
  return ActorCriticGrad<S>(m);
}

/// What a workspace is for.
enum class WorkspaceKind {
  Inference,  ///< act() only: estimator encoders, gate, expert actors
  Training,   ///< everything: critics, estimator losses, backward passes
};

template <class S>
struct ActorCriticWorkspace {
  Index max_batch = 0;
  Index batch = 0;  ///< batch of the last act()
  WorkspaceKind kind = WorkspaceKind::Inference;
  StateEstimatorWorkspace<S> state;
  TerrainEstimatorWorkspace<S> terrain;
  Matrix<S> policy_input;  ///< [o_t, v̂, z_H, heights, z_E] (n_policy_input x max_batch)
  GateWorkspace<S> gate;
  Matrix<S> ones;  ///< Base's constant weight (1 x max_batch)
  MixtureWorkspace<S> actors;
  MixtureWorkspace<S> critics;  ///< training only
  Matrix<S> d_gate_weights;     ///< dL/dw (n_experts x max_batch), training only
  Matrix<S> critic_weights;     ///< the detached weights the value used (n_experts x max_batch)
  Matrix<S> terrain_input;      ///< CMoE training: [heights, z_E] (93 x max_batch)
  Matrix<S> contrastive_input;  ///< CMoE training: the contrastive pass's policy input
  GateWorkspace<S> contrastive_gate;    ///< CMoE training: the contrastive pass's gate
  ContrastiveWorkspace<S> contrastive;  ///< CMoE training
};

template <class S>
ActorCriticWorkspace<S> make_workspace(const ActorCritic<S>& m, Index max_batch,
                                       WorkspaceKind kind = WorkspaceKind::Training) {
  CMOE_ASSERT(max_batch >= 1, "make_workspace: max_batch must be >= 1");
  const bool training = kind == WorkspaceKind::Training;
  ActorCriticWorkspace<S> ws;
  ws.max_batch = max_batch;
  ws.kind = kind;
  ws.state = make_workspace(m.state_estimator, max_batch, training);
  if (m.config.has_terrain_estimator())
    ws.terrain = make_workspace(m.terrain_estimator, max_batch, training);
  ws.policy_input = Matrix<S>::Zero(m.n_policy_input(), max_batch);
  if (m.config.has_gate()) ws.gate = make_workspace(m.gate, max_batch);
  ws.ones = Matrix<S>::Ones(1, max_batch);
  ws.actors = make_workspace(m.actors, max_batch);
  if (training) {
    ws.critics = make_workspace(m.critics, max_batch);
    ws.d_gate_weights = Matrix<S>::Zero(m.n_experts(), max_batch);
    ws.critic_weights = Matrix<S>::Zero(m.n_experts(), max_batch);
    if (m.config.has_contrastive()) {
      ws.terrain_input = Matrix<S>::Zero(m.contrastive.terrain_projector.n_in(), max_batch);
      ws.contrastive_input = Matrix<S>::Zero(m.n_policy_input(), max_batch);
      ws.contrastive_gate = make_workspace(m.gate, max_batch);
      ws.contrastive = make_workspace(m.contrastive, max_batch);
    }
  }
  return ws;
}

/// The gate weights of the last act() (n_experts x batch; Base: ones).
template <class S>
auto gate_weights(const ActorCriticWorkspace<S>& ws) noexcept {
  return ws.actors.weights.leftCols(ws.batch);
}

/// The action mean of the last act() (n_actions x batch).
template <class S>
auto action_mean(const ActorCriticWorkspace<S>& ws) noexcept {
  return ws.actors.out.leftCols(ws.batch);
}

namespace detail {
// Writes [o_t, v̂, z_H, heights, z_E] of actor observations into x (n_policy_input x B), running
// the estimators' encoders in ws.state / ws.terrain. z_H = mu, or mu + eps exp(log_var / 2)
// when `latent_noise` (n_latent x B) is given.
template <class S, class X>
CMOE_REALTIME void build_policy_input_into(const ActorCritic<S>& m, ActorCriticWorkspace<S>& ws,
                                           const ConstMatrixRef<S>& actor_obs,
                                           const ConstMatrixRef<S>* latent_noise, X&& x) noexcept {
  const Index B = actor_obs.cols();
  const auto& L = m.config.observation;
  const Index frame = frame_size_of(L);
  const Index history = L.history * frame;
  const Index n_heights = L.height_rows * L.height_cols;
  CMOE_ASSERT(actor_obs.rows() == history + n_heights, "act: actor observation size");
  CMOE_ASSERT(B >= 1 && B <= ws.max_batch, "act: batch exceeds the workspace");
  encode(m.state_estimator, ws.state, actor_obs.topRows(history));
  const Index nv = m.state_estimator.n_velocity(), nz = m.state_estimator.n_latent();
  Index at = 0;
  x.middleRows(at, frame) = actor_obs.topRows(frame);
  at += frame;
  x.middleRows(at, nv) = ws.state.velocity.leftCols(B);
  at += nv;
  if (latent_noise == nullptr) {
    x.middleRows(at, nz) = ws.state.mu.leftCols(B);
  } else {
    CMOE_ASSERT(latent_noise->rows() == nz && latent_noise->cols() == B, "act: latent noise shape");
    x.middleRows(at, nz) =
        (ws.state.mu.leftCols(B).array() +
         latent_noise->array() * (S(0.5) * ws.state.log_var.leftCols(B).array()).exp())
            .matrix();
  }
  at += nz;
  x.middleRows(at, n_heights) = actor_obs.bottomRows(n_heights);
  at += n_heights;
  if (m.config.has_terrain_estimator()) {
    encode(m.terrain_estimator, ws.terrain, actor_obs.bottomRows(n_heights));
    x.middleRows(at, m.terrain_estimator.n_latent()) = ws.terrain.latent.leftCols(B);
  }
}
}  // namespace detail

/// The policy input [o_t, v̂, z_H, heights, z_E] of actor observations (n_actor_obs x B), built
/// in `ws.policy_input`. The estimators' outputs are constants of the policy. z_H = mu (the
/// estimator in evaluation mode), or, with `latent_noise` eps (n_latent x B), the sample
/// mu + eps exp(log_var / 2) that the authors' policy sees in training mode.
template <class S>
CMOE_REALTIME void build_policy_input(const ActorCritic<S>& m, ActorCriticWorkspace<S>& ws,
                                      const ConstMatrixRef<S>& actor_obs,
                                      const ConstMatrixRef<S>* latent_noise = nullptr) noexcept {
  detail::build_policy_input_into(m, ws, actor_obs, latent_noise,
                                  ws.policy_input.leftCols(actor_obs.cols()));
}

/// The policy: action mean (n_actions x B) for actor observations (n_actor_obs x B), with the
/// gate weights in `gate_weights(ws)`. An `ablation` removes one expert (inference only);
/// `latent_noise` samples z_H as in training (see `build_policy_input`). Allocation-free at
/// batch 1.
template <class S>
CMOE_REALTIME auto act(const ActorCritic<S>& m, ActorCriticWorkspace<S>& ws,
                       const ConstMatrixRef<S>& actor_obs, const ExpertAblation& ablation = {},
                       const ConstMatrixRef<S>* latent_noise = nullptr) noexcept {
  const Index B = actor_obs.cols();
  build_policy_input(m, ws, actor_obs, latent_noise);
  ws.batch = B;
  const auto x = ws.policy_input.leftCols(B);
  if (m.config.has_gate()) {
    const auto w = forward(m.gate, ws.gate, x);
    forward(m.actors, ws.actors, x, w, ablation);
  } else {
    forward(m.actors, ws.actors, x, ws.ones.leftCols(B));
  }
  return action_mean(ws);
}

/// The value (1 x B) of critic observations (n_critic_obs x B), mixed with the gate weights of
/// the last act() on the same batch, detached (training workspace).
template <class S>
auto evaluate(const ActorCritic<S>& m, ActorCriticWorkspace<S>& ws,
              const ConstMatrixRef<S>& critic_obs) noexcept {
  const Index B = critic_obs.cols();
  CMOE_ASSERT(ws.kind == WorkspaceKind::Training, "evaluate: needs a training workspace");
  CMOE_ASSERT(B == ws.batch, "evaluate: batch differs from the last act()");
  ws.critic_weights.leftCols(B) = gate_weights(ws);
  return forward(m.critics, ws.critics, critic_obs, ws.critic_weights.leftCols(B));
}

/// Back-propagates dL/dmu (n_actions x B) of the last act() into the expert actors and the
/// gate. `d_gate_extra` (n_experts x B), when given, is added to dL/dw before the gate's
/// backward (the contrastive loss's gradient). The estimators receive nothing: their outputs
/// are constants in the policy, as in the authors' code.
template <class S>
void actor_backward(const ActorCritic<S>& m, ActorCriticWorkspace<S>& ws,
                    const ConstMatrixRef<S>& d_mean, ActorCriticGrad<S>& grad,
                    const ConstMatrixRef<S>* d_gate_extra = nullptr) noexcept {
  const Index B = ws.batch;
  CMOE_ASSERT(ws.kind == WorkspaceKind::Training, "actor_backward: needs a training workspace");
  if (!m.config.has_gate()) {
    backward(m.actors, ws.actors, d_mean, grad.actors);
    return;
  }
  auto dw = ws.d_gate_weights.leftCols(B);
  backward(m.actors, ws.actors, d_mean, grad.actors, dw);
  if (d_gate_extra != nullptr) dw += *d_gate_extra;
  backward(m.gate, ws.gate, dw, grad.gate);
}

/// Back-propagates dL/dV (1 x B) of the last evaluate() into the expert critics (the weights are
/// constants).
template <class S>
void critic_backward(const ActorCritic<S>& m, ActorCriticWorkspace<S>& ws,
                     const ConstMatrixRef<S>& d_value, ActorCriticGrad<S>& grad) noexcept {
  backward(m.critics, ws.critics, d_value, grad.critics);
}

/// The CMoE contrastive loss of actor observations (n_actor_obs x B), as the authors'
/// compute_contrastive_loss does it: the policy input is rebuilt with the current estimators
/// (z_H sampled when `latent_noise` is given, as in training mode), the gate runs again on it
/// (in `ws.contrastive_gate`, so the last act() stays intact for its backward), and the loss
/// pairs those gate weights with [heights, z_E]. With `grad`, the gradient of the head and, through
/// the gate weights, of the gate is accumulated; dL/dw stays in `ws.contrastive.d_gate`. CMoE
/// variant, training workspace; the prototypes must have been normalised
/// (`normalize_prototypes`).
template <class S>
ContrastiveLoss contrastive_loss(const ActorCritic<S>& m, ActorCriticWorkspace<S>& ws,
                                 const ConstMatrixRef<S>& actor_obs, const ContrastiveOptions& o,
                                 ActorCriticGrad<S>* grad,
                                 const ConstMatrixRef<S>* latent_noise = nullptr) noexcept {
  const Index B = actor_obs.cols();
  CMOE_ASSERT(m.config.has_contrastive(), "contrastive_loss: the model has no contrastive head");
  CMOE_ASSERT(ws.kind == WorkspaceKind::Training, "contrastive_loss: needs a training workspace");
  auto x = ws.contrastive_input.leftCols(B);
  detail::build_policy_input_into(m, ws, actor_obs, latent_noise, x);
  const auto w = forward(m.gate, ws.contrastive_gate, x);
  const Index n_heights = m.terrain_estimator.n_input();
  auto h = ws.terrain_input.leftCols(B);
  h.topRows(n_heights) = actor_obs.bottomRows(n_heights);
  h.bottomRows(m.terrain_estimator.n_latent()) = ws.terrain.latent.leftCols(B);
  ContrastiveLoss L = contrastive_loss(m.contrastive, ws.contrastive, w, h, o,
                                       grad != nullptr ? &grad->contrastive : nullptr);
  if (grad != nullptr && L.status.ok())
    backward(m.gate, ws.contrastive_gate, ws.contrastive.d_gate.leftCols(B), grad->gate);
  return L;
}

}  // namespace cmoe
