// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// A legged robot's description as data, and the Unitree G1 12-DoF legs of the authors' setup
/// (unitree_rl_gym's g1_12dof.urdf and the CMoE G1 config):
///
///   joints, URDF order: left hip_pitch, hip_roll, hip_yaw, knee, ankle_pitch, ankle_roll, then
///   the same six on the right; default angles [-0.1, 0, 0, 0.3, -0.2, 0] per leg; kp [100, 100,
///   100, 150, 40, 40], kd [2, 2, 2, 4, 2, 2]; effort limits [88, 139, 88, 139, 50, 50] N m;
///   velocity limits [32, 20, 32, 20, 37, 37] rad/s; position limits hip_pitch [-2.531, 2.880],
///   hip_roll [-0.524, 2.967] (right: mirrored), hip_yaw +-2.758, knee [-0.087, 2.880],
///   ankle_pitch [-0.873, 0.524], ankle_roll +-0.262.
///   control: q_target = q_default + 0.25 a, PD torque kp (q_target - q) - kd q̇ clipped to the
///   effort limits; policy at 50 Hz (simulation 0.005 s x 4).
///   geometry: hip pitch axes at y = +-0.0645 m, 0.1027 m below the pelvis; hip roll to knee
///   0.306 m, knee to ankle 0.300 m, ankle pitch to roll 0.018 m; the sole 0.17 x 0.06 m with 4
///   sample points; pelvis 0.784 m above the sole at the default pose; 32.1 kg.
///
/// Joints are matched by name: `make_joint_remap` computes, once, the permutation between two
/// orders (a simulator's and the policy's) and refuses unknown, missing or repeated names.

#include "cmoe/core/config.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"

#include <array>    // array
#include <cmath>    // isfinite
#include <string>   // string
#include <utility>  // move
#include <vector>   // vector

namespace cmoe {

struct JointSpec {
  std::string name;
  double lower = 0, upper = 0;  ///< position limits (rad)
  double velocity_limit = 0;    ///< rad/s
  double effort_limit = 0;      ///< N m
  double default_position = 0;  ///< q0 (rad)
  double kp = 0, kd = 0;        ///< PD gains
};

struct FootSpec {
  std::string body;                                  ///< the link whose frame the points are in
  std::vector<std::array<double, 3>> sole_points;   ///< in that frame (m)
};

struct RobotDescription {
  std::string name;
  std::vector<JointSpec> joints;  ///< the policy's order
  std::vector<FootSpec> feet;     ///< left, right
  double action_scale = 0.25;
  double sim_dt = 0.005;
  Index decimation = 4;
  double base_height_target = 0.75;  ///< the paper's base-height term target (m)
  double foot_height = 0.035;        ///< sole below the foot frame, for the base height (m)
  double soft_dof_pos_limit = 0.9;   ///< fraction of the range kept by the limit term
  double soft_dof_vel_limit = 1.0;
  double soft_torque_limit = 1.0;
  double action_clip = 100.0;
  // geometry (m, kg)
  double hip_offset_y = 0.0645, hip_drop = 0.1027, thigh_length = 0.306, shank_length = 0.300,
         ankle_length = 0.018, sole_length = 0.17, sole_width = 0.06, standing_height = 0.784,
         mass = 32.1;

  Index n_joints() const noexcept { return static_cast<Index>(joints.size()); }
  double policy_dt() const noexcept { return sim_dt * static_cast<double>(decimation); }
  /// The index of a joint, or -1.
  Index index_of(const std::string& joint) const noexcept {
    for (std::size_t i = 0; i < joints.size(); ++i)
      if (joints[i].name == joint) return static_cast<Index>(i);
    return -1;
  }
  std::vector<std::string> joint_names() const {
    std::vector<std::string> n;
    for (const auto& j : joints) n.push_back(j.name);
    return n;
  }
};

/// The G1's 12 leg joints and the authors' settings (see the file comment).
inline RobotDescription g1_description() {
  RobotDescription r;
  r.name = "unitree_g1_12dof";
  const char* names[] = {"hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll"};
  const double lower[] = {-2.531, -0.524, -2.758, -0.087, -0.873, -0.262};
  const double upper[] = {2.880, 2.967, 2.758, 2.880, 0.524, 0.262};
  const double vel[] = {32, 20, 32, 20, 37, 37};
  const double eff[] = {88, 139, 88, 139, 50, 50};
  const double q0[] = {-0.1, 0, 0, 0.3, -0.2, 0};
  const double kp[] = {100, 100, 100, 150, 40, 40};
  const double kd[] = {2, 2, 2, 4, 2, 2};
  for (const char* side : {"left", "right"}) {
    const bool right = std::string(side) == "right";
    for (int k = 0; k < 6; ++k) {
      JointSpec j;
      j.name = std::string(side) + "_" + names[k] + "_joint";
      j.lower = lower[k];
      j.upper = upper[k];
      if (right && k == 1) {  // hip roll is mirrored
        j.lower = -upper[k];
        j.upper = -lower[k];
      }
      j.velocity_limit = vel[k];
      j.effort_limit = eff[k];
      j.default_position = q0[k];
      j.kp = kp[k];
      j.kd = kd[k];
      r.joints.push_back(std::move(j));
    }
    FootSpec f;
    f.body = std::string(side) + "_ankle_roll_link";
    for (double x : {-0.05, 0.12})
      for (double y : {-0.025, 0.025}) f.sole_points.push_back({x, y, -0.03});
    r.feet.push_back(std::move(f));
  }
  return r;
}

/// Checks names (non-empty, unique), ranges (lower < upper, positive limits and time step, a
/// default inside the range, non-negative gains) and the control settings.
inline Status validate(const RobotDescription& r) {
  if (r.joints.empty()) return make_error(ErrorCode::InvalidArgument, "joints", "at least one", "none");
  for (std::size_t i = 0; i < r.joints.size(); ++i) {
    const JointSpec& j = r.joints[i];
    const std::string path = "joints/" + std::to_string(i);
    if (j.name.empty()) return make_error(ErrorCode::InvalidArgument, path + "/name", "a name", "empty");
    for (std::size_t k = 0; k < i; ++k)
      if (r.joints[k].name == j.name)
        return make_error(ErrorCode::InvalidArgument, path + "/name", "unique names", "repeated " + j.name);
    const double v[] = {j.lower, j.upper, j.velocity_limit, j.effort_limit, j.default_position, j.kp, j.kd};
    for (double x : v)
      if (!std::isfinite(x)) return make_error(ErrorCode::NonFinite, path, "finite values", "NaN or Inf", j.name);
    if (!(j.lower < j.upper))
      return make_error(ErrorCode::OutOfRange, path, "lower < upper", std::to_string(j.lower) + " >= " + std::to_string(j.upper), j.name);
    if (!(j.velocity_limit > 0 && j.effort_limit > 0))
      return make_error(ErrorCode::OutOfRange, path, "positive velocity and effort limits", "<= 0", j.name);
    if (j.default_position < j.lower || j.default_position > j.upper)
      return make_error(ErrorCode::OutOfRange, path + "/default_position", "inside the range",
                        std::to_string(j.default_position), j.name);
    if (j.kp < 0 || j.kd < 0) return make_error(ErrorCode::OutOfRange, path, "kp, kd >= 0", "negative", j.name);
  }
  if (!(r.sim_dt > 0 && std::isfinite(r.sim_dt)) || r.decimation < 1)
    return make_error(ErrorCode::OutOfRange, "sim_dt/decimation", "> 0 and >= 1", std::to_string(r.sim_dt));
  if (!(r.action_scale > 0 && std::isfinite(r.action_scale)))
    return make_error(ErrorCode::OutOfRange, "action_scale", "> 0", std::to_string(r.action_scale));
  if (!(r.soft_dof_pos_limit > 0 && r.soft_dof_pos_limit <= 1))
    return make_error(ErrorCode::OutOfRange, "soft_dof_pos_limit", "in (0, 1]", std::to_string(r.soft_dof_pos_limit));
  return {};
}

/// The permutation from one joint order to another, matched by name: target[i] = source[index[i]].
struct JointRemap {
  std::vector<Index> source_index;  ///< for each target joint, its index in the source order

  Index size() const noexcept { return static_cast<Index>(source_index.size()); }
  /// dst (target order) from src (source order); both of the remap's size.
  template <class Src, class Dst>
  void apply(const Src& src, Dst& dst) const noexcept {
    for (std::size_t i = 0; i < source_index.size(); ++i)
      dst[static_cast<Index>(i)] = src[source_index[i]];
  }
  /// The other direction: src (source order) from dst (target order).
  template <class Dst, class Src>
  void invert(const Dst& dst, Src& src) const noexcept {
    for (std::size_t i = 0; i < source_index.size(); ++i)
      src[source_index[i]] = dst[static_cast<Index>(i)];
  }
};

/// The remap from `source` names to `target` names. Both lists must hold the same names, each
/// once; an error names the first unknown, missing or repeated one.
inline Result<JointRemap> make_joint_remap(const std::vector<std::string>& source,
                                           const std::vector<std::string>& target) {
  auto find = [](const std::vector<std::string>& v, const std::string& s) -> Index {
    for (std::size_t i = 0; i < v.size(); ++i)
      if (v[i] == s) return static_cast<Index>(i);
    return -1;
  };
  for (std::size_t i = 0; i < source.size(); ++i)
    if (find(source, source[i]) != static_cast<Index>(i))
      return make_error(ErrorCode::InvalidArgument, "source/" + std::to_string(i), "unique joint names",
                        "repeated " + source[i]);
  for (std::size_t i = 0; i < target.size(); ++i)
    if (find(target, target[i]) != static_cast<Index>(i))
      return make_error(ErrorCode::InvalidArgument, "target/" + std::to_string(i), "unique joint names",
                        "repeated " + target[i]);
  JointRemap r;
  for (std::size_t i = 0; i < target.size(); ++i) {
    const Index k = find(source, target[i]);
    if (k < 0)
      return make_error(ErrorCode::InvalidArgument, "target/" + std::to_string(i),
                        "a joint the source has", "unknown " + target[i]);
    r.source_index.push_back(k);
  }
  for (std::size_t i = 0; i < source.size(); ++i)
    if (find(target, source[i]) < 0)
      return make_error(ErrorCode::InvalidArgument, "source/" + std::to_string(i),
                        "a joint the target has", "missing " + source[i] + " in the target");
  return r;
}

}  // namespace cmoe
