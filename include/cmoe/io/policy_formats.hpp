// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Model-file format of the actor-critics (kind "cmoe_actor_critic"). The config carries every
/// size, the variant and the observation layout, so a file says how to build the observation it
/// expects:
///
///     {"variant": "cmoe", "activation": "elu",
///      "observation": {"n_actions": 12, "history": 10, "height_rows": 11, "height_cols": 7,
///                      "command_lin_vel_scale": 2, ..., "critic_disturbance": true},
///      "state_estimator": {"n_input": 450, "encoder_hidden": [128, 64, 32], "n_latent": 16,
///                          "n_velocity": 3, "decoder_hidden": [32, 64, 128], "n_target": 45},
///      "terrain_estimator": {...},             // not for vanilla_moe
///      "n_experts": 5, "gate_hidden": [128],   // no gate_hidden for base
///      "actor_hidden": [512, 256, 128], "critic_hidden": [512, 256, 128],
///      "contrastive": {"gate_projector_hidden": [128, 64], "terrain_projector_hidden": [128, 64],
///                      "n_embedding": 16, "n_prototypes": 32},   // cmoe only
///      "init_std": 1.0,
///      "layout": {"frame": [...], "actor": [...], "critic": [...], "policy_input": [...]}}
///
/// `layout` is derived from the rest and written for readers (each term: name, offset, size,
/// scale); when a file has one it must equal the layout the config produces.

#include "cmoe/core/status.hpp"
#include "cmoe/io/fields.hpp"
#include "cmoe/io/model_file.hpp"
#include "cmoe/io/nn_formats.hpp"
#include "cmoe/policy/actor_critic.hpp"

#include <string>  // string
#include <vector>  // vector

namespace cmoe::io {

namespace detail {

inline Json index_list(const std::vector<Index>& v) {
  Json a = Json::array();
  for (Index x : v) a.push_back(x);
  return a;
}

inline Json terms_json(const std::vector<ObsTerm>& terms) {
  Json a = Json::array();
  for (const auto& t : terms)
    a.push_back(Json{{"name", t.name}, {"offset", t.offset}, {"size", t.size}, {"scale", t.scale}});
  return a;
}

inline Json layout_json(const ActorCriticConfig& c) {
  const ObservationLayout L = layout_of(c);
  return Json{{"frame", terms_json(L.frame)},
              {"actor", terms_json(L.actor)},
              {"critic", terms_json(L.critic)},
              {"policy_input", terms_json(policy_input_terms(
                                   L, c.state_estimator.n_velocity, c.state_estimator.n_latent,
                                   c.has_terrain_estimator() ? c.terrain_estimator.n_latent : 0))}};
}

}  // namespace detail

/// The observation config as a JSON object.
inline Json observation_config_json(const ObservationConfig& o) {
  return Json{{"n_actions", o.n_actions},
              {"history", o.history},
              {"height_rows", o.height_rows},
              {"height_cols", o.height_cols},
              {"command_lin_vel_scale", o.command_lin_vel_scale},
              {"command_yaw_rate_scale", o.command_yaw_rate_scale},
              {"ang_vel_scale", o.ang_vel_scale},
              {"gravity_scale", o.gravity_scale},
              {"dof_pos_scale", o.dof_pos_scale},
              {"dof_vel_scale", o.dof_vel_scale},
              {"action_scale", o.action_scale},
              {"lin_vel_scale", o.lin_vel_scale},
              {"height_scale", o.height_scale},
              {"critic_disturbance", o.critic_disturbance}};
}

/// Reads an observation config (every field required).
inline Result<ObservationConfig> read_observation_config(const Json& j, const std::string& path) {
  if (Status s = expect_object(j, path); !s) return s.error();
  if (Status s = check_keys(
          j, path,
          {"n_actions", "history", "height_rows", "height_cols", "command_lin_vel_scale",
           "command_yaw_rate_scale", "ang_vel_scale", "gravity_scale", "dof_pos_scale",
           "dof_vel_scale", "action_scale", "lin_vel_scale", "height_scale", "critic_disturbance"});
      !s)
    return s.error();
  ObservationConfig o;
  struct IntField {
    const char* key;
    Index* out;
  };
  for (const IntField& f :
       {IntField{"n_actions", &o.n_actions}, IntField{"history", &o.history},
        IntField{"height_rows", &o.height_rows}, IntField{"height_cols", &o.height_cols}}) {
    auto v = read_field(j, path, f.key, read_int, 1, 4096);
    if (!v) return v.error();
    *f.out = static_cast<Index>(v.value());
  }
  struct NumField {
    const char* key;
    double* out;
  };
  for (const NumField& f :
       {NumField{"command_lin_vel_scale", &o.command_lin_vel_scale},
        NumField{"command_yaw_rate_scale", &o.command_yaw_rate_scale},
        NumField{"ang_vel_scale", &o.ang_vel_scale}, NumField{"gravity_scale", &o.gravity_scale},
        NumField{"dof_pos_scale", &o.dof_pos_scale}, NumField{"dof_vel_scale", &o.dof_vel_scale},
        NumField{"action_scale", &o.action_scale}, NumField{"lin_vel_scale", &o.lin_vel_scale},
        NumField{"height_scale", &o.height_scale}}) {
    auto v = read_field(j, path, f.key, read_number, -1e6, 1e6);
    if (!v) return v.error();
    *f.out = v.value();
  }
  auto dist = read_field(j, path, "critic_disturbance", read_bool);
  if (!dist) return dist.error();
  o.critic_disturbance = dist.value();
  return o;
}

/// The actor-critic config as a JSON object (with the derived layout).
inline Json actor_critic_config_json(const ActorCriticConfig& c) {
  Json j = Json::object();
  j["variant"] = to_string(c.variant);
  j["activation"] = to_string(c.activation);
  j["observation"] = observation_config_json(c.observation);
  const auto& se = c.state_estimator;
  j["state_estimator"] = Json{{"n_input", se.n_input},
                              {"encoder_hidden", detail::index_list(se.encoder_hidden)},
                              {"n_latent", se.n_latent},
                              {"n_velocity", se.n_velocity},
                              {"decoder_hidden", detail::index_list(se.decoder_hidden)},
                              {"n_target", se.n_target}};
  if (c.has_terrain_estimator()) {
    const auto& te = c.terrain_estimator;
    j["terrain_estimator"] = Json{{"n_input", te.n_input},
                                  {"encoder_hidden", detail::index_list(te.encoder_hidden)},
                                  {"n_latent", te.n_latent},
                                  {"decoder_hidden", detail::index_list(te.decoder_hidden)}};
  }
  j["n_experts"] = c.n_experts;
  if (c.has_gate()) j["gate_hidden"] = detail::index_list(c.gate_hidden);
  j["actor_hidden"] = detail::index_list(c.actor_hidden);
  j["critic_hidden"] = detail::index_list(c.critic_hidden);
  if (c.has_contrastive())
    j["contrastive"] =
        Json{{"gate_projector_hidden", detail::index_list(c.gate_projector_hidden)},
             {"terrain_projector_hidden", detail::index_list(c.terrain_projector_hidden)},
             {"n_embedding", c.n_embedding},
             {"n_prototypes", c.n_prototypes}};
  j["init_std"] = c.init_std;
  j["layout"] = detail::layout_json(c);
  return j;
}

/// Reads and validates an actor-critic config; sizes are bounded by `opt.max_dim` and the
/// parameter count by `opt.max_elements` before anything is allocated.
inline Result<ActorCriticConfig> read_actor_critic_config(const Json& j, const std::string& path,
                                                          const LoadOptions& opt = {}) {
  if (Status s = expect_object(j, path); !s) return s.error();
  if (Status s = check_keys(j, path,
                            {"variant", "activation", "observation", "state_estimator",
                             "terrain_estimator", "n_experts", "gate_hidden", "actor_hidden",
                             "critic_hidden", "contrastive", "init_std", "layout"});
      !s)
    return s.error();
  ActorCriticConfig c;
  auto variant = read_field(j, path, "variant", read_string);
  if (!variant) return variant.error();
  if (!policy_variant_from_string(variant.value(), c.variant))
    return make_error(ErrorCode::OutOfRange, child_path(path, "variant"),
                      "\"cmoe\", \"vanilla_moe\" or \"base\"", "\"" + variant.value() + "\"");
  auto act = read_field(j, path, "activation", read_activation);
  if (!act) return act.error();
  c.activation = act.value();
  c.state_estimator.activation = c.activation;
  c.terrain_estimator.activation = c.activation;

  auto obs_field = require_field(j, path, "observation");
  if (!obs_field) return obs_field.error();
  auto obs = read_observation_config(*obs_field.value(), child_path(path, "observation"));
  if (!obs) return obs.error();
  c.observation = obs.value();

  const std::int64_t D = opt.max_dim;
  auto dims = [&](const Json& parent, const std::string& ppath, const char* key,
                  std::vector<Index>& out, std::size_t min_len) -> Status {
    auto v = read_field(parent, ppath, key, read_index_list, min_len, std::size_t(64),
                        std::int64_t(1), D);
    if (!v) return v.error();
    out = v.value();
    return {};
  };
  auto size = [&](const Json& parent, const std::string& ppath, const char* key,
                  Index& out) -> Status {
    auto v = read_field(parent, ppath, key, read_int, std::int64_t(1), D);
    if (!v) return v.error();
    out = static_cast<Index>(v.value());
    return {};
  };

  {
    const std::string sp = child_path(path, "state_estimator");
    auto f = require_field(j, path, "state_estimator");
    if (!f) return f.error();
    const Json& se = *f.value();
    if (Status s = expect_object(se, sp); !s) return s.error();
    if (Status s = check_keys(
            se, sp,
            {"n_input", "encoder_hidden", "n_latent", "n_velocity", "decoder_hidden", "n_target"});
        !s)
      return s.error();
    auto& t = c.state_estimator;
    for (Status s :
         {size(se, sp, "n_input", t.n_input), dims(se, sp, "encoder_hidden", t.encoder_hidden, 1),
          size(se, sp, "n_latent", t.n_latent), size(se, sp, "n_velocity", t.n_velocity),
          dims(se, sp, "decoder_hidden", t.decoder_hidden, 0),
          size(se, sp, "n_target", t.n_target)})
      if (!s) return s.error();
  }
  const Json* te = find_field(j, "terrain_estimator");
  if (c.has_terrain_estimator()) {
    const std::string tp = child_path(path, "terrain_estimator");
    if (te == nullptr)
      return make_error(ErrorCode::MissingField, tp, "the terrain estimator's sizes", "nothing");
    if (Status s = expect_object(*te, tp); !s) return s.error();
    if (Status s = check_keys(*te, tp, {"n_input", "encoder_hidden", "n_latent", "decoder_hidden"});
        !s)
      return s.error();
    auto& t = c.terrain_estimator;
    for (Status s :
         {size(*te, tp, "n_input", t.n_input), dims(*te, tp, "encoder_hidden", t.encoder_hidden, 1),
          size(*te, tp, "n_latent", t.n_latent),
          dims(*te, tp, "decoder_hidden", t.decoder_hidden, 0)})
      if (!s) return s.error();
  } else if (te != nullptr) {
    return make_error(ErrorCode::UnknownField, child_path(path, "terrain_estimator"), "nothing",
                      "the sizes of a terrain estimator", "a vanilla_moe has no terrain estimator");
  }
  if (Status s = size(j, path, "n_experts", c.n_experts); !s) return s.error();
  const Json* gh = find_field(j, "gate_hidden");
  if (c.has_gate()) {
    if (Status s = dims(j, path, "gate_hidden", c.gate_hidden, 0); !s) return s.error();
  } else if (gh != nullptr) {
    return make_error(ErrorCode::UnknownField, child_path(path, "gate_hidden"), "nothing",
                      describe(*gh), "a base policy has no gate");
  }
  if (Status s = dims(j, path, "actor_hidden", c.actor_hidden, 0); !s) return s.error();
  if (Status s = dims(j, path, "critic_hidden", c.critic_hidden, 0); !s) return s.error();
  const Json* con = find_field(j, "contrastive");
  if (c.has_contrastive()) {
    const std::string cp = child_path(path, "contrastive");
    if (con == nullptr)
      return make_error(ErrorCode::MissingField, cp, "the contrastive sizes", "nothing");
    if (Status s = expect_object(*con, cp); !s) return s.error();
    if (Status s = check_keys(
            *con, cp,
            {"gate_projector_hidden", "terrain_projector_hidden", "n_embedding", "n_prototypes"});
        !s)
      return s.error();
    for (Status s : {dims(*con, cp, "gate_projector_hidden", c.gate_projector_hidden, 0),
                     dims(*con, cp, "terrain_projector_hidden", c.terrain_projector_hidden, 0),
                     size(*con, cp, "n_embedding", c.n_embedding),
                     size(*con, cp, "n_prototypes", c.n_prototypes)})
      if (!s) return s.error();
  } else if (con != nullptr) {
    return make_error(ErrorCode::UnknownField, child_path(path, "contrastive"), "nothing",
                      describe(*con), "only a cmoe policy has contrastive parts");
  }
  auto init_std = read_field(j, path, "init_std", read_number, 1e-6, 1e6);
  if (!init_std) return init_std.error();
  c.init_std = init_std.value();

  if (Status s = validate(c); !s) {
    Error e = s.error();
    e.path = path + (e.path.empty() ? "" : "/" + e.path);
    return e;
  }
  // bound the parameter count before the caller allocates (each term < 2^50 with D <= 2^24)
  auto mlp_params = [](const std::vector<Index>& d) {
    std::int64_t n = 0;
    for (std::size_t k = 0; k + 1 < d.size(); ++k)
      n += static_cast<std::int64_t>(d[k] + 1) * static_cast<std::int64_t>(d[k + 1]);
    return n;
  };
  using cmoe::detail::join_dims;
  const ObservationLayout L = layout_of(c);
  const Index n_in = policy_input_size(c), n_act = c.observation.n_actions;
  const auto& se = c.state_estimator;
  const auto& tc = c.terrain_estimator;
  std::int64_t params =
      static_cast<std::int64_t>(c.n_experts) *
          (mlp_params(join_dims(n_in, c.actor_hidden, n_act)) +
           mlp_params(join_dims(L.critic_size, c.critic_hidden, 1))) +
      mlp_params(join_dims(se.n_input, se.encoder_hidden, se.n_latent)) * 2 +
      mlp_params(join_dims(se.n_latent + se.n_velocity, se.decoder_hidden, se.n_target));
  if (c.has_gate()) params += mlp_params(join_dims(n_in, c.gate_hidden, c.n_experts));
  if (c.has_terrain_estimator())
    params += mlp_params(join_dims(tc.n_input, tc.encoder_hidden, tc.n_latent)) * 2 +
              mlp_params(join_dims(tc.n_latent, tc.decoder_hidden, tc.n_input));
  if (c.has_contrastive())
    params += mlp_params(join_dims(c.n_experts, c.gate_projector_hidden, c.n_embedding)) +
              mlp_params(
                  join_dims(L.n_heights + tc.n_latent, c.terrain_projector_hidden, c.n_embedding)) +
              static_cast<std::int64_t>(c.n_prototypes) * c.n_embedding;
  if (params > opt.max_elements)
    return make_error(ErrorCode::TooLarge, path,
                      "at most " + std::to_string(opt.max_elements) + " parameters",
                      std::to_string(params));

  if (const Json* layout = find_field(j, "layout"); layout != nullptr) {
    const Json expected = detail::layout_json(c);
    if (*layout != expected)
      return make_error(ErrorCode::InvalidArgument, child_path(path, "layout"),
                        "the layout the config produces", "a different layout",
                        "the file's observation layout disagrees with its sizes");
  }
  return c;
}

template <class S>
struct ModelFormat<ActorCritic<S>> {
  static constexpr const char* kind = "cmoe_actor_critic";
  static Json config(const ActorCritic<S>& m) { return actor_critic_config_json(m.config); }
  static Result<ActorCritic<S>> from_config(const Json& j, const std::string& path,
                                            const LoadOptions& opt) {
    auto c = read_actor_critic_config(j, path, opt);
    if (!c) return c.error();
    return ActorCritic<S>(c.value());
  }
};

}  // namespace cmoe::io
