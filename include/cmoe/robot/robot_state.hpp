// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The state a simulator reports and the reward terms read, in stated frames:
///
///   world frame   z up; base_position, feet positions and velocities, contact forces
///   base frame    base_lin_vel, base_ang_vel, projected_gravity (the unit gravity vector seen
///                 from the base: (0, 0, -1) when level)
///   quaternion    base_quat_wxyz = (w, x, y, z), rotating base-frame vectors into the world
///                 (Isaac Gym stores (x, y, z, w); MuJoCo (w, x, y, z))
///   joints        the policy's order (robot/description.hpp), radians, rad/s, N m
///
/// Helpers compute the projected gravity and the yaw from the quaternion.

#include "cmoe/core/config.hpp"
#include "cmoe/core/types.hpp"

CMOE_EIGEN_INCLUDE_BEGIN  // GCC bug 105593, see core/types.hpp
#include <Eigen/Geometry>
CMOE_EIGEN_INCLUDE_END

#include <cmath>   // atan2
#include <vector>  // vector

namespace cmoe {

struct FootState {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();       ///< world (m)
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();       ///< world (m/s)
  Eigen::Vector3d contact_force = Eigen::Vector3d::Zero();  ///< world (N)
  Eigen::Vector3d position_base = Eigen::Vector3d::Zero();  ///< relative to the base, in its frame
  bool contact = false;           ///< |F| > the contact threshold (the authors: 2 N)
  bool contact_filtered = false;  ///< contact or the previous step's contact
  double air_time = 0;            ///< seconds since the last contact
  bool first_contact = false;     ///< touched down this step after being in the air
  std::vector<double> sole_heights;  ///< each sole sample point's height above the terrain (m)
  bool at_edge = false;              ///< the foot's cell is on the terrain's edge mask
};

struct RobotState {
  Eigen::Vector3d base_position = Eigen::Vector3d::Zero();
  Eigen::Vector4d base_quat_wxyz = Eigen::Vector4d(1, 0, 0, 0);
  Eigen::Vector3d base_lin_vel = Eigen::Vector3d::Zero();  ///< base frame
  Eigen::Vector3d base_ang_vel = Eigen::Vector3d::Zero();  ///< base frame
  Eigen::Vector3d projected_gravity = Eigen::Vector3d(0, 0, -1);
  Vector<double> q, qd, qdd, tau;  ///< joints (policy order)
  Vector<double> last_qd;          ///< the previous step's velocities
  std::vector<FootState> feet;     ///< left, right
  std::vector<double> penalised_contact_forces;  ///< |F| of the bodies whose contact is penalised (hips, knees)
  Index illegal_contacts = 0;     ///< bodies whose contact ends the episode (pelvis, torso) touching
  Vector<double> action, last_action, last_last_action;  ///< raw network outputs (clipped +-100)
  Eigen::Vector3d command = Eigen::Vector3d::Zero();  ///< (v_x, v_y, yaw rate)
  double heading_command = 0;  ///< desired heading (rad)
  double heading = 0;          ///< current heading (rad)
  int terrain_type = 0;        ///< a TerrainType value
  Index terrain_level = 0;

  /// Zero state for n joints and the given feet (each with `sole_points` sample points).
  static RobotState zeros(Index n_joints, Index n_feet = 2, Index sole_points = 4) {
    RobotState s;
    for (Vector<double>* v : {&s.q, &s.qd, &s.qdd, &s.tau, &s.last_qd, &s.action, &s.last_action,
                              &s.last_last_action})
      *v = Vector<double>::Zero(n_joints);
    s.feet.resize(static_cast<std::size_t>(n_feet));
    for (auto& f : s.feet) f.sole_heights.assign(static_cast<std::size_t>(sole_points), 0.0);
    return s;
  }
};

/// The rotation of a (w, x, y, z) quaternion (normalised first; a zero quaternion is identity).
inline Eigen::Matrix3d rotation_wxyz(const Eigen::Vector4d& q) {
  const double n = q.norm();
  if (!(n > 0) || !std::isfinite(n)) return Eigen::Matrix3d::Identity();
  return Eigen::Quaterniond(q(0) / n, q(1) / n, q(2) / n, q(3) / n).toRotationMatrix();
}

/// Gravity's direction (0, 0, -1) seen from the base: R^T (0, 0, -1).
inline Eigen::Vector3d projected_gravity_wxyz(const Eigen::Vector4d& q) {
  return rotation_wxyz(q).transpose() * Eigen::Vector3d(0, 0, -1);
}

/// The yaw (heading of the base's x axis in the world's xy plane).
inline double yaw_wxyz(const Eigen::Vector4d& q) {
  const Eigen::Vector3d fwd = rotation_wxyz(q) * Eigen::Vector3d::UnitX();
  return std::atan2(fwd.y(), fwd.x());
}

}  // namespace cmoe
