// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Policy files (kind "cmoe_policy"): a network, the PolicySpec it was trained under and a test
/// vector, in one model file (model_file.hpp has the envelope):
///
///     "config": {
///       "actor_critic": {...},            // as in a "cmoe_actor_critic" file
///       "spec": {
///         "robot": {"name": "unitree_g1_12dof", "action_scale": 0.25, "action_clip": 100,
///                   "sim_dt": 0.005, "decimation": 4,
///                   "joints": [{"name": "left_hip_pitch_joint", "lower": -2.531, "upper": 2.88,
///                               "velocity_limit": 32, "effort_limit": 88,
///                               "default_position": -0.1, "kp": 100, "kd": 2}, ...]},
///         "observation": {...},           // the network's observation config, repeated
///         "map": {"rows": 11, "cols": 7, "x_min": -0.1, "y_min": -0.3, "dx": 0.1, "dy": 0.1,
///                 "order": "x_outer", "frame": "absolute", "yaw": "noise_only",
///                 "readout": "mean4", "base_offset": 0.5, "relative_clip": 1},
///         "observation_clip": 100},
///       "test_vector": {"observation": [527 numbers], "action": [12 numbers],
///                       "tolerance": 1e-5}      // optional
///     },
///     "tensors": {...}                    // the actor-critic's
///
/// `load_policy` reads the file, checks that the spec fits the network and that the network
/// reproduces its test vector (errors name the file and the path); the spec's robot carries the
/// control fields (joints, action scale and clip, timing), the rest of a RobotDescription keeps
/// its defaults.

#include "cmoe/core/status.hpp"
#include "cmoe/deploy/policy_package.hpp"
#include "cmoe/deploy/policy_spec.hpp"
#include "cmoe/io/fields.hpp"
#include "cmoe/io/model_file.hpp"
#include "cmoe/io/policy_formats.hpp"

#include <string>  // string
#include <vector>  // vector

namespace cmoe::io {

namespace detail {

inline Json float_array(const Vector<float>& v) {
  Json a = Json::array();
  for (Index i = 0; i < v.size(); ++i) a.push_back(static_cast<double>(v(i)));
  return a;
}

// an array of exactly n finite numbers
inline Result<Vector<float>> read_float_array(const Json& j, const std::string& path, Index n) {
  if (!j.is_array() || static_cast<Index>(j.size()) != n)
    return make_error(ErrorCode::ShapeMismatch, path, "an array of " + std::to_string(n) + " numbers", describe(j));
  Vector<float> v(n);
  for (Index i = 0; i < n; ++i) {
    auto x = read_number(j[static_cast<std::size_t>(i)], child_path(path, static_cast<std::size_t>(i)), -3.0e38, 3.0e38);
    if (!x) return x.error();
    v(i) = static_cast<float>(x.value());
  }
  return v;
}

template <class E>
Result<E> read_enum(const Json& j, const std::string& path, std::initializer_list<std::pair<const char*, E>> names) {
  auto s = read_string(j, path);
  if (!s) return s.error();
  std::string known;
  for (const auto& [n, e] : names) {
    if (s.value() == n) return e;
    known += (known.empty() ? "" : ", ") + std::string(n);
  }
  return make_error(ErrorCode::OutOfRange, path, "one of " + known, "\"" + s.value() + "\"");
}

}  // namespace detail

/// The control fields of a robot description as JSON.
inline Json robot_control_json(const RobotDescription& r) {
  Json joints = Json::array();
  for (const JointSpec& j : r.joints)
    joints.push_back(Json{{"name", j.name},
                          {"lower", j.lower},
                          {"upper", j.upper},
                          {"velocity_limit", j.velocity_limit},
                          {"effort_limit", j.effort_limit},
                          {"default_position", j.default_position},
                          {"kp", j.kp},
                          {"kd", j.kd}});
  return Json{{"name", r.name},           {"action_scale", r.action_scale}, {"action_clip", r.action_clip},
              {"sim_dt", r.sim_dt},       {"decimation", r.decimation},     {"joints", std::move(joints)}};
}

/// Reads the control fields of a robot description (every field required); the rest of the
/// description keeps its defaults. Validated.
inline Result<RobotDescription> read_robot_control(const Json& j, const std::string& path) {
  if (Status s = expect_object(j, path); !s) return s.error();
  if (Status s = check_keys(j, path, {"name", "action_scale", "action_clip", "sim_dt", "decimation", "joints"}); !s)
    return s.error();
  RobotDescription r;
  auto name = read_field(j, path, "name", read_string);
  if (!name) return name.error();
  r.name = name.value();
  for (const auto& [key, out] : {std::pair<const char*, double*>{"action_scale", &r.action_scale},
                                 {"action_clip", &r.action_clip},
                                 {"sim_dt", &r.sim_dt}}) {
    auto v = read_field(j, path, key, read_number, -1e6, 1e6);
    if (!v) return v.error();
    *out = v.value();
  }
  auto dec = read_field(j, path, "decimation", read_int, 1, 1000);
  if (!dec) return dec.error();
  r.decimation = static_cast<Index>(dec.value());
  auto js = require_field(j, path, "joints");
  if (!js) return js.error();
  const std::string jp = child_path(path, "joints");
  const Json& ja = *js.value();
  if (!ja.is_array() || ja.empty() || ja.size() > 4096)
    return make_error(ErrorCode::WrongType, jp, "an array of 1 to 4096 joints", describe(ja));
  for (std::size_t i = 0; i < ja.size(); ++i) {
    const std::string p = child_path(jp, i);
    const Json& e = ja[i];
    if (Status s = expect_object(e, p); !s) return s.error();
    if (Status s = check_keys(e, p, {"name", "lower", "upper", "velocity_limit", "effort_limit", "default_position", "kp", "kd"}); !s)
      return s.error();
    JointSpec js_;
    auto n = read_field(e, p, "name", read_string);
    if (!n) return n.error();
    js_.name = n.value();
    for (const auto& [key, out] : {std::pair<const char*, double*>{"lower", &js_.lower},
                                   {"upper", &js_.upper},
                                   {"velocity_limit", &js_.velocity_limit},
                                   {"effort_limit", &js_.effort_limit},
                                   {"default_position", &js_.default_position},
                                   {"kp", &js_.kp},
                                   {"kd", &js_.kd}}) {
      auto v = read_field(e, p, key, read_number, -1e6, 1e6);
      if (!v) return v.error();
      *out = v.value();
    }
    r.joints.push_back(std::move(js_));
  }
  if (Status s = validate(r); !s) {
    Error e = s.error();
    e.path = path + "/" + e.path;
    return e;
  }
  return r;
}

/// The elevation map config as JSON (with the grid order, always x outer).
inline Json elevation_map_json(const ElevationMapConfig& m) {
  return Json{{"rows", m.rows},
              {"cols", m.cols},
              {"x_min", m.x_min},
              {"y_min", m.y_min},
              {"dx", m.dx},
              {"dy", m.dy},
              {"order", "x_outer"},
              {"frame", m.frame == HeightFrame::Absolute ? "absolute" : "relative_to_base"},
              {"yaw", m.yaw == YawAlignment::NoiseOnly ? "noise_only" : "robot_yaw_plus_noise"},
              {"readout", to_string(m.readout)},
              {"base_offset", m.base_offset},
              {"relative_clip", m.relative_clip}};
}

/// Reads an elevation map config (every field required). Validated.
inline Result<ElevationMapConfig> read_elevation_map(const Json& j, const std::string& path) {
  if (Status s = expect_object(j, path); !s) return s.error();
  if (Status s = check_keys(j, path, {"rows", "cols", "x_min", "y_min", "dx", "dy", "order", "frame", "yaw", "readout", "base_offset",
                                      "relative_clip"});
      !s)
    return s.error();
  ElevationMapConfig m;
  for (const auto& [key, out] : {std::pair<const char*, Index*>{"rows", &m.rows}, {"cols", &m.cols}}) {
    auto v = read_field(j, path, key, read_int, 1, 4096);
    if (!v) return v.error();
    *out = static_cast<Index>(v.value());
  }
  for (const auto& [key, out] : {std::pair<const char*, double*>{"x_min", &m.x_min},
                                 {"y_min", &m.y_min},
                                 {"dx", &m.dx},
                                 {"dy", &m.dy},
                                 {"base_offset", &m.base_offset},
                                 {"relative_clip", &m.relative_clip}}) {
    auto v = read_field(j, path, key, read_number, -1e3, 1e3);
    if (!v) return v.error();
    *out = v.value();
  }
  auto order = read_field(j, path, "order", read_string);
  if (!order) return order.error();
  if (order.value() != "x_outer")
    return make_error(ErrorCode::OutOfRange, child_path(path, "order"), "\"x_outer\" (index ix cols + iy)", "\"" + order.value() + "\"");
  auto fr = require_field(j, path, "frame");
  if (!fr) return fr.error();
  auto frame = detail::read_enum<HeightFrame>(*fr.value(), child_path(path, "frame"),
                                              {{"absolute", HeightFrame::Absolute}, {"relative_to_base", HeightFrame::RelativeToBase}});
  if (!frame) return frame.error();
  m.frame = frame.value();
  auto yw = require_field(j, path, "yaw");
  if (!yw) return yw.error();
  auto yaw = detail::read_enum<YawAlignment>(*yw.value(), child_path(path, "yaw"),
                                             {{"noise_only", YawAlignment::NoiseOnly}, {"robot_yaw_plus_noise", YawAlignment::RobotYawPlusNoise}});
  if (!yaw) return yaw.error();
  m.yaw = yaw.value();
  auto ro = require_field(j, path, "readout");
  if (!ro) return ro.error();
  auto readout = detail::read_enum<HeightReadout>(*ro.value(), child_path(path, "readout"),
                                                  {{"nearest", HeightReadout::Nearest},
                                                   {"min3", HeightReadout::Min3},
                                                   {"mean3", HeightReadout::Mean3},
                                                   {"mean4", HeightReadout::Mean4},
                                                   {"bilinear", HeightReadout::Bilinear}});
  if (!readout) return readout.error();
  m.readout = readout.value();
  if (Status s = validate(m); !s) {
    Error e = s.error();
    e.path = path + "/" + e.path;
    return e;
  }
  return m;
}

/// The policy spec as JSON.
inline Json policy_spec_json(const PolicySpec& s) {
  return Json{{"robot", robot_control_json(s.robot)},
              {"observation", observation_config_json(s.observation)},
              {"map", elevation_map_json(s.map)},
              {"observation_clip", s.observation_clip}};
}

/// Reads a policy spec (every field required). Validated.
inline Result<PolicySpec> read_policy_spec(const Json& j, const std::string& path) {
  if (Status s = expect_object(j, path); !s) return s.error();
  if (Status s = check_keys(j, path, {"robot", "observation", "map", "observation_clip"}); !s) return s.error();
  PolicySpec spec;
  auto robot = read_field(j, path, "robot", read_robot_control);
  if (!robot) return robot.error();
  spec.robot = std::move(robot).value();
  auto obs = read_field(j, path, "observation", read_observation_config);
  if (!obs) return obs.error();
  spec.observation = obs.value();
  auto map = read_field(j, path, "map", read_elevation_map);
  if (!map) return map.error();
  spec.map = map.value();
  auto clip = read_field(j, path, "observation_clip", read_number, 0.0, 1e9);
  if (!clip) return clip.error();
  spec.observation_clip = clip.value();
  if (Status s = validate(spec); !s) {
    Error e = s.error();
    e.path = path + "/" + e.path;
    return e;
  }
  return spec;
}

template <>
struct ModelFormat<PolicyPackage> {
  static constexpr const char* kind = "cmoe_policy";
  static Json config(const PolicyPackage& p) {
    Json c = Json{{"actor_critic", actor_critic_config_json(p.network.config)}, {"spec", policy_spec_json(p.spec)}};
    if (!p.test.empty())
      c["test_vector"] = Json{{"observation", detail::float_array(p.test.observation)},
                              {"action", detail::float_array(p.test.action)},
                              {"tolerance", p.test.tolerance}};
    return c;
  }
  static Result<PolicyPackage> from_config(const Json& j, const std::string& path, const LoadOptions& opt) {
    if (Status s = check_keys(j, path, {"actor_critic", "spec", "test_vector"}); !s) return s.error();
    auto ac = require_field(j, path, "actor_critic");
    if (!ac) return ac.error();
    auto c = read_actor_critic_config(*ac.value(), child_path(path, "actor_critic"), opt);
    if (!c) return c.error();
    PolicyPackage p;
    p.network = ActorCritic<float>(c.value());
    auto spec = read_field(j, path, "spec", read_policy_spec);
    if (!spec) return spec.error();
    p.spec = std::move(spec).value();
    if (!(p.spec.observation == p.network.config.observation))
      return make_error(ErrorCode::ShapeMismatch, child_path(child_path(path, "spec"), "observation"),
                        "the actor-critic's observation config", "another");
    if (const Json* tv = find_field(j, "test_vector"); tv != nullptr) {
      const std::string tp = child_path(path, "test_vector");
      if (Status s = expect_object(*tv, tp); !s) return s.error();
      if (Status s = check_keys(*tv, tp, {"observation", "action", "tolerance"}); !s) return s.error();
      const Index n_obs = p.network.layout().actor_size, n_act = p.network.config.observation.n_actions;
      auto o = read_field(*tv, tp, "observation", detail::read_float_array, n_obs);
      if (!o) return o.error();
      auto a = read_field(*tv, tp, "action", detail::read_float_array, n_act);
      if (!a) return a.error();
      auto tol = read_field(*tv, tp, "tolerance", read_number, 1e-12, 0.5);
      if (!tol) return tol.error();
      p.test.observation = std::move(o).value();
      p.test.action = std::move(a).value();
      p.test.tolerance = tol.value();
    }
    return p;
  }
};

namespace detail {
inline Result<PolicyPackage> checked_policy(Result<PolicyPackage> r, const std::string& name) {
  if (!r) return r;
  if (Status s = check_test_vector(r.value()); !s) return in_file(s.error(), name);
  return r;
}
}  // namespace detail

/// Loads a policy file and checks it: the spec fits the network, the network reproduces its test
/// vector. Errors name the file and the path.
inline Result<PolicyPackage> load_policy(const std::string& path, const LoadOptions& opt = {}) {
  return detail::checked_policy(load_model<PolicyPackage>(path, opt), path);
}

/// The same from bytes in memory.
inline Result<PolicyPackage> load_policy_from_memory(const void* data, std::size_t size, const std::string& name = "<memory>",
                                                     const LoadOptions& opt = {}) {
  return detail::checked_policy(load_model_from_memory<PolicyPackage>(data, size, name, opt), name);
}

/// The network of an actor-critic file ("cmoe_actor_critic") or of a policy file
/// ("cmoe_policy", whose spec and test vector are checked first): what a tool that only runs
/// the network (cmoe_run, cmoe_benchmark) reads.
inline Result<ActorCritic<float>> load_network(const std::string& path, const LoadOptions& opt = {}) {
  auto ac = load_model<ActorCritic<float>>(path, opt);
  if (ac.ok() || !(ac.error().code == ErrorCode::Format && ac.error().path == "/kind")) return ac;
  auto p = load_policy(path, opt);
  if (!p) return p.error();
  return std::move(p).value().network;
}

/// Writes a policy file (refused when the parts do not fit: validate(PolicyPackage)).
inline Status save_policy(const PolicyPackage& p, const std::string& path, Encoding encoding = Encoding::Auto,
                          const Json& metadata = Json::object()) {
  if (Status s = validate(p); !s) return detail::in_file(s.error(), path);
  return save_model(p, path, encoding, metadata);
}

}  // namespace cmoe::io
