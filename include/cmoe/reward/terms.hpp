// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The 20 terms of the paper's reward table, each a pure function of the `RobotState` (and the
/// robot description), computed as the authors' code computes them (humanoid.py), before
/// weighting:
///
///   tracking_lin_vel        exp(-|c_xy - v_xy|^2 / sigma), sigma = 0.25, v in the base frame
///   tracking_yaw            exp(-|wrap(psi_cmd - psi)|)
///   lin_vel_z               v_z^2
///   ang_vel_xy              w_x^2 + w_y^2
///   orientation             g_x^2 + g_y^2 (projected gravity)
///   base_height             (h - h_target)^2, h = z_base - (mean z of the feet in contact, or of
///                           all feet when none is, - foot_height)
///   feet_stumble            1 if any foot has |F_xy| > 3 |F_z|
///   collision               number of penalised bodies with |F| > 0.1 N
///   feet_lateral_distance   min(|y_L - y_R| - d_min, d_max - d_min), y in the base frame
///                           (d_min 0.18, d_max 0.24; no lower clamp, as the authors)
///   feet_air_time           sum over feet of (t_air - 0.5) on first contact
///   feet_ground_parallel    sum over feet of the (unbiased) variance of the sole points'
///                           heights above the terrain
///   hip_dof_error           sum of (q - q0)^2 over the hip roll and yaw joints
///   dof_acc                 sum of ((q̇_prev - q̇) / dt)^2
///   dof_vel                 sum of q̇^2
///   torques                 sum of tau^2
///   action_rate             sum of (a_{t-1} - a_t)^2
///   dof_pos_limits          sum of ReLU(q_lo - q) + ReLU(q - q_hi) over soft limits: the range
///                           shrunk about its middle to soft_dof_pos_limit (0.9) of its width
///   dof_vel_limits          sum of clip(|q̇| - soft q̇_max, 0, 1)
///   torque_limits           sum of ReLU(|tau| - soft tau_max)
///   feet_edge               number of feet in (filtered) contact on the edge mask, where the rule
///                           enables it (reward/reward_set.hpp)

#include "cmoe/core/angle.hpp"
#include "cmoe/core/config.hpp"
#include "cmoe/robot/description.hpp"
#include "cmoe/robot/robot_state.hpp"

#include <algorithm>  // min, max, clamp
#include <cmath>      // exp, abs
#include <string>     // string
#include <vector>     // vector

namespace cmoe {

enum class RewardTerm {
  TrackingLinVel, TrackingYaw, LinVelZ, AngVelXY, Orientation, BaseHeight, FeetStumble,
  Collision, FeetLateralDistance, FeetAirTime, FeetGroundParallel, HipDofError, DofAcc, DofVel,
  Torques, ActionRate, DofPosLimits, DofVelLimits, TorqueLimits, FeetEdge,
};
inline constexpr int kRewardTermCount = 20;

inline const char* to_string(RewardTerm t) noexcept {
  static const char* names[] = {
      "tracking_lin_vel", "tracking_yaw", "lin_vel_z", "ang_vel_xy", "orientation", "base_height",
      "feet_stumble", "collision", "feet_lateral_distance", "feet_air_time", "feet_ground_parallel",
      "hip_dof_error", "dof_acc", "dof_vel", "torques", "action_rate", "dof_pos_limits",
      "dof_vel_limits", "torque_limits", "feet_edge"};
  const int i = static_cast<int>(t);
  return i >= 0 && i < kRewardTermCount ? names[i] : "unknown";
}

inline bool reward_term_from_string(const std::string& s, RewardTerm& out) noexcept {
  for (int i = 0; i < kRewardTermCount; ++i)
    if (s == to_string(static_cast<RewardTerm>(i))) {
      out = static_cast<RewardTerm>(i);
      return true;
    }
  return false;
}

/// The parameters the terms use (the authors' values).
struct RewardParams {
  double tracking_sigma = 0.25;
  double air_time_target = 0.5;
  double min_feet_distance = 0.18;
  double max_feet_distance = 0.24;
  double stumble_ratio = 3.0;       ///< legged_gym uses 5
  double collision_force = 0.1;     ///< N
  double dt = 0.02;                 ///< policy step (dof_acc)
};

namespace detail {
// (one pass over the name, no search per word: this runs for every joint at every step)
inline bool is_hip_roll_or_yaw(const std::string& n) noexcept {
  const std::size_t L = n.size();
  for (std::size_t i = 0; i + 7 <= L; ++i) {
    if (n[i] != 'h' || n.compare(i, 4, "hip_") != 0) continue;
    if (n.compare(i + 4, 3, "yaw") == 0) return true;
    if (i + 8 <= L && n.compare(i + 4, 4, "roll") == 0) return true;
  }
  return false;
}
inline double sample_variance(const std::vector<double>& v) noexcept {
  if (v.size() < 2) return 0.0;
  double m = 0;
  for (double x : v) m += x;
  m /= static_cast<double>(v.size());
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return s / static_cast<double>(v.size() - 1);
}
}  // namespace detail

/// The base height the base-height term uses.
inline double measured_base_height(const RobotState& s, const RobotDescription& r) noexcept {
  double sum = 0;
  int n = 0;
  for (const auto& f : s.feet)
    if (f.contact_filtered) {
      sum += f.position.z();
      ++n;
    }
  if (n == 0) {
    for (const auto& f : s.feet) sum += f.position.z();
    n = static_cast<int>(s.feet.size());
  }
  const double feet_z = n > 0 ? sum / n : 0.0;
  return s.base_position.z() - (feet_z - r.foot_height);
}

/// The joints that terms select by name (the hip term: hip roll and yaw), found once per robot
/// description so that a step does not read the names again.
struct RewardJointSets {
  std::vector<Index> hip_roll_yaw;
};

inline RewardJointSets reward_joint_sets(const RobotDescription& r) {
  RewardJointSets j;
  for (Index i = 0; i < r.n_joints(); ++i)
    if (detail::is_hip_roll_or_yaw(r.joints[static_cast<std::size_t>(i)].name)) j.hip_roll_yaw.push_back(i);
  return j;
}

/// The unweighted value of one term. `joints`, when given, must come from reward_joint_sets(r);
/// without it the names are read.
inline double reward_term(RewardTerm t, const RobotState& s, const RobotDescription& r,
                          const RewardParams& p, const RewardJointSets* joints = nullptr) {
  const Index n = r.n_joints();
  switch (t) {
    case RewardTerm::TrackingLinVel: {
      const double e = (s.command.head<2>() - s.base_lin_vel.head<2>()).squaredNorm();
      return std::exp(-e / p.tracking_sigma);
    }
    case RewardTerm::TrackingYaw:
      return std::exp(-std::abs(wrap_to_pi(s.heading_command - s.heading)));
    case RewardTerm::LinVelZ: return s.base_lin_vel.z() * s.base_lin_vel.z();
    case RewardTerm::AngVelXY: return s.base_ang_vel.head<2>().squaredNorm();
    case RewardTerm::Orientation: return s.projected_gravity.head<2>().squaredNorm();
    case RewardTerm::BaseHeight: {
      const double d = measured_base_height(s, r) - r.base_height_target;
      return d * d;
    }
    case RewardTerm::FeetStumble:
      for (const auto& f : s.feet)
        if (f.contact_force.head<2>().norm() > p.stumble_ratio * std::abs(f.contact_force.z())) return 1.0;
      return 0.0;
    case RewardTerm::Collision: {
      double c = 0;
      for (double F : s.penalised_contact_forces) c += F > p.collision_force ? 1.0 : 0.0;
      return c;
    }
    case RewardTerm::FeetLateralDistance: {
      if (s.feet.size() < 2) return 0.0;
      const double d = std::abs(s.feet[0].position_base.y() - s.feet[1].position_base.y());
      return std::min(d - p.min_feet_distance, p.max_feet_distance - p.min_feet_distance);
    }
    case RewardTerm::FeetAirTime: {
      double sum = 0;
      for (const auto& f : s.feet)
        if (f.first_contact) sum += f.air_time - p.air_time_target;
      return sum;
    }
    case RewardTerm::FeetGroundParallel: {
      double sum = 0;
      for (const auto& f : s.feet) sum += detail::sample_variance(f.sole_heights);
      return sum;
    }
    case RewardTerm::HipDofError: {
      double sum = 0;
      if (joints) {
        for (Index i : joints->hip_roll_yaw) {
          const double e = s.q(i) - r.joints[static_cast<std::size_t>(i)].default_position;
          sum += e * e;
        }
        return sum;
      }
      for (Index i = 0; i < n; ++i)
        if (detail::is_hip_roll_or_yaw(r.joints[static_cast<std::size_t>(i)].name)) {
          const double e = s.q(i) - r.joints[static_cast<std::size_t>(i)].default_position;
          sum += e * e;
        }
      return sum;
    }
    case RewardTerm::DofAcc: return ((s.last_qd - s.qd) / p.dt).squaredNorm();
    case RewardTerm::DofVel: return s.qd.squaredNorm();
    case RewardTerm::Torques: return s.tau.squaredNorm();
    case RewardTerm::ActionRate: return (s.last_action - s.action).squaredNorm();
    case RewardTerm::DofPosLimits: {
      double sum = 0;
      for (Index i = 0; i < n; ++i) {
        const JointSpec& j = r.joints[static_cast<std::size_t>(i)];
        const double mid = 0.5 * (j.lower + j.upper), half = 0.5 * (j.upper - j.lower) * r.soft_dof_pos_limit;
        sum += std::max(0.0, (mid - half) - s.q(i)) + std::max(0.0, s.q(i) - (mid + half));
      }
      return sum;
    }
    case RewardTerm::DofVelLimits: {
      double sum = 0;
      for (Index i = 0; i < n; ++i)
        sum += std::clamp(std::abs(s.qd(i)) - r.joints[static_cast<std::size_t>(i)].velocity_limit * r.soft_dof_vel_limit, 0.0, 1.0);
      return sum;
    }
    case RewardTerm::TorqueLimits: {
      double sum = 0;
      for (Index i = 0; i < n; ++i)
        sum += std::max(0.0, std::abs(s.tau(i)) - r.joints[static_cast<std::size_t>(i)].effort_limit * r.soft_torque_limit);
      return sum;
    }
    case RewardTerm::FeetEdge: {
      double c = 0;
      for (const auto& f : s.feet) c += (f.contact_filtered && f.at_edge) ? 1.0 : 0.0;
      return c;
    }
  }
  return 0.0;
}

/// The authors' air-time bookkeeping for one step: first contact = (air time > 0) and contact;
/// air time += dt; the term reads it; then air time resets where the foot is in contact. Call
/// `begin` before computing the rewards and `end` after.
inline void feet_air_time_begin(RobotState& s, double dt) noexcept {
  for (auto& f : s.feet) {
    f.first_contact = f.air_time > 0.0 && f.contact_filtered;
    f.air_time += dt;
  }
}
inline void feet_air_time_end(RobotState& s) noexcept {
  for (auto& f : s.feet)
    if (f.contact_filtered) f.air_time = 0.0;
}

}  // namespace cmoe
