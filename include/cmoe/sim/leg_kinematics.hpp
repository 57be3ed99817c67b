// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Forward and inverse kinematics of one G1 leg in the base (pelvis) frame.
///
/// The chain, in joint order (robot/description.hpp): hip pitch (y), hip roll (x), hip yaw (z),
/// knee (y), ankle pitch (y), ankle roll (x). The hip pitch axis sits at (0, +-hip_offset_y,
/// -hip_drop) in the base frame; the hip roll/yaw point is `hip_chain_drop` below it, the knee
/// `thigh_length` below that, the ankle `shank_length` below the knee and the ankle roll
/// (foot frame) `ankle_length` below the ankle, each along the rotated -z. With these lengths the
/// pelvis stands 0.792 m above the sole at the zero pose and 0.787 m at the default pose (the
/// G1 URDF: 0.792 and 0.784). Positive pitch swings the foot backwards (-x), positive knee
/// folds the shank backwards, positive roll moves the foot towards +y.

#include "cmoe/core/angle.hpp"
#include "cmoe/core/sincos.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/robot/description.hpp"

CMOE_EIGEN_INCLUDE_BEGIN  // GCC bug 105593, see core/types.hpp
#include <Eigen/Geometry>
#include <Eigen/LU>
CMOE_EIGEN_INCLUDE_END

#include <algorithm>  // clamp
#include <array>      // array
#include <cmath>      // sin, cos, acos, atan2

namespace cmoe {

/// The lengths of a leg.
struct LegGeometry {
  double hip_offset_y = 0.0645;
  double hip_drop = 0.1027;
  double hip_chain_drop = 0.0353;  ///< hip pitch axis to the hip roll/yaw point
  double thigh_length = 0.306;
  double shank_length = 0.300;
  double ankle_length = 0.018;
  std::array<Eigen::Vector3d, 4> sole_points{
      {Eigen::Vector3d(-0.05, -0.025, -0.03), Eigen::Vector3d(-0.05, 0.025, -0.03),
       Eigen::Vector3d(0.12, -0.025, -0.03), Eigen::Vector3d(0.12, 0.025, -0.03)}};

  /// The geometry of a robot description's leg lengths (and its first foot's sole points).
  static LegGeometry from(const RobotDescription& r) {
    LegGeometry g;
    g.hip_offset_y = r.hip_offset_y;
    g.hip_drop = r.hip_drop;
    g.thigh_length = r.thigh_length;
    g.shank_length = r.shank_length;
    g.ankle_length = r.ankle_length;
    if (!r.feet.empty() && r.feet[0].sole_points.size() == 4)
      for (std::size_t k = 0; k < 4; ++k)
        g.sole_points[k] = Eigen::Vector3d(r.feet[0].sole_points[k][0], r.feet[0].sole_points[k][1],
                                           r.feet[0].sole_points[k][2]);
    return g;
  }
  /// The sole's depth below the foot frame (m).
  double sole_depth() const noexcept { return -sole_points[0].z(); }
};

/// Every frame of one leg in the base frame: joint points and axes (for the Jacobian), the
/// foot pose and the sole points.
struct LegFrames {
  std::array<Eigen::Vector3d, 6> joint_point{};  ///< where each joint's axis passes
  std::array<Eigen::Vector3d, 6> joint_axis{};   ///< unit axis of each joint
  Eigen::Vector3d knee = Eigen::Vector3d::Zero(), ankle = Eigen::Vector3d::Zero();
  Eigen::Vector3d foot = Eigen::Vector3d::Zero();  ///< the ankle roll (foot) frame's origin
  Eigen::Matrix3d foot_rotation = Eigen::Matrix3d::Identity();
  std::array<Eigen::Vector3d, 4> sole{};
};

namespace detail {
inline Eigen::Matrix3d rot_x(double c, double s) noexcept {
  Eigen::Matrix3d R;
  R << 1, 0, 0, 0, c, -s, 0, s, c;
  return R;
}
inline Eigen::Matrix3d rot_y(double c, double s) noexcept {
  Eigen::Matrix3d R;
  R << c, 0, s, 0, 1, 0, -s, 0, c;
  return R;
}
inline Eigen::Matrix3d rot_z(double c, double s) noexcept {
  Eigen::Matrix3d R;
  R << c, -s, 0, s, c, 0, 0, 0, 1;
  return R;
}
inline Eigen::Matrix3d rot_x(double a) noexcept { return rot_x(std::cos(a), std::sin(a)); }
inline Eigen::Matrix3d rot_y(double a) noexcept { return rot_y(std::cos(a), std::sin(a)); }
inline Eigen::Matrix3d rot_z(double a) noexcept { return rot_z(std::cos(a), std::sin(a)); }
/// The rotation vector (axis times angle, the angle in [0, pi]) of rotation matrix R, as
/// Eigen::AngleAxisd gives it. Small angles (sin < 0.1, the harness's per-step turns) sum the
/// series of asin(s) / s to s^8 (relative error below 1e-11) instead of calling atan2; angles
/// near pi, where the skew part no longer fixes the axis, go through AngleAxisd.
inline Eigen::Vector3d rotation_log(const Eigen::Matrix3d& R) noexcept {
  const Eigen::Vector3d v(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));  // 2 sin(a) axis
  const double s = 0.5 * v.norm(), c = 0.5 * (R.trace() - 1.0);
  if (s < 0.1 && c > 0.0) {
    const double s2 = s * s;
    const double k = 1.0 + s2 * (1.0 / 6 + s2 * (3.0 / 40 + s2 * (5.0 / 112 + s2 * (35.0 / 1152))));
    return (0.5 * k) * v;
  }
  if (c > -0.99) return (0.5 * std::atan2(s, c) / s) * v;
  const Eigen::AngleAxisd aa(R);
  return aa.axis() * aa.angle();
}
}  // namespace detail

/// Forward kinematics of the leg on side `side` (+1 left, -1 right) from its six joint angles
/// and their sines and cosines (sq[i] = sin q[i], cq[i] = cos q[i]).
inline void leg_forward_kinematics(const LegGeometry& g, int side, const double* sq, const double* cq,
                                   LegFrames& f) noexcept {
  const Eigen::Vector3d hip(0, side * g.hip_offset_y, -g.hip_drop);
  const Eigen::Matrix3d R1 = detail::rot_y(cq[0], sq[0]);
  const Eigen::Vector3d p_roll = hip - g.hip_chain_drop * R1.col(2);
  const Eigen::Matrix3d R2 = R1 * detail::rot_x(cq[1], sq[1]);
  const Eigen::Matrix3d R3 = R2 * detail::rot_z(cq[2], sq[2]);
  f.knee = p_roll - g.thigh_length * R3.col(2);
  const Eigen::Matrix3d R4 = R3 * detail::rot_y(cq[3], sq[3]);
  f.ankle = f.knee - g.shank_length * R4.col(2);
  const Eigen::Matrix3d R5 = R4 * detail::rot_y(cq[4], sq[4]);
  f.foot = f.ankle - g.ankle_length * R5.col(2);
  f.foot_rotation = R5 * detail::rot_x(cq[5], sq[5]);
  f.joint_point = {hip, p_roll, p_roll, f.knee, f.ankle, f.foot};
  f.joint_axis = {Eigen::Vector3d::UnitY(), R1.col(0), R2.col(2), R3.col(1), R4.col(1), R5.col(0)};
  for (std::size_t k = 0; k < 4; ++k) f.sole[k] = f.foot + f.foot_rotation * g.sole_points[k];
}

/// Forward kinematics of the leg on side `side` (+1 left, -1 right) from its six joint angles.
inline void leg_forward_kinematics(const LegGeometry& g, int side, const double* q, LegFrames& f) noexcept {
  double sq[6], cq[6];
  detail::sincos_block<8>(q, 6, sq, cq);
  leg_forward_kinematics(g, side, sq, cq, f);
}

/// The foot frame's Jacobian in the base frame: rows 0-2 the origin's velocity, rows 3-5 the
/// angular velocity, per unit rate of each of the six joints.
inline Eigen::Matrix<double, 6, 6> foot_jacobian(const LegFrames& f) noexcept {
  Eigen::Matrix<double, 6, 6> J;
  for (int i = 0; i < 6; ++i) {
    const Eigen::Vector3d& a = f.joint_axis[static_cast<std::size_t>(i)];
    J.block<3, 1>(0, i) = a.cross(f.foot - f.joint_point[static_cast<std::size_t>(i)]);
    J.block<3, 1>(3, i) = a;
  }
  return J;
}

/// Sagittal inverse kinematics: the hip pitch, knee and ankle pitch that put the foot frame at
/// `foot` (base frame, x and z; y is the hip's) with the foot's pitch `foot_pitch` relative to
/// the base, hip roll, yaw and ankle roll zero. Out-of-reach targets are pulled onto the
/// reachable sphere. Writes q[0..5].
inline void leg_inverse_kinematics_sagittal(const LegGeometry& g, double foot_x, double foot_z, double foot_pitch,
                                            double* q) noexcept {
  // the ankle point: foot frame minus the ankle segment rotated by the foot pitch
  // R_y(p) (0, 0, -l) = (-l sin p, 0, -l cos p): the foot sits that far from the ankle
  const double ankle_x = foot_x + g.ankle_length * std::sin(foot_pitch);
  const double ankle_z = foot_z + g.ankle_length * std::cos(foot_pitch);
  const double hx = ankle_x, hz = ankle_z + g.hip_drop;  // relative to the hip pitch point
  const double a = g.hip_chain_drop + g.thigh_length, b = g.shank_length;
  double r = std::sqrt(hx * hx + hz * hz);
  r = std::clamp(r, std::abs(a - b) + 1e-6, a + b - 1e-6);
  // knee angle: law of cosines, positive folds backwards
  const double cos_k = std::clamp((a * a + b * b - r * r) / (2 * a * b), -1.0, 1.0);
  const double knee = kPi - std::acos(cos_k);
  // the direction of the hip-to-ankle line, as a pitch: R_y(t)(0,0,-1) = (-sin t, 0, -cos t)
  const double line = std::atan2(-hx, -hz);
  const double cos_alpha = std::clamp((a * a + r * r - b * b) / (2 * a * r), -1.0, 1.0);
  const double hip = line - std::acos(cos_alpha);
  q[0] = hip;
  q[1] = 0;
  q[2] = 0;
  q[3] = knee;
  q[4] = foot_pitch - hip - knee;
  q[5] = 0;
}

/// Full inverse kinematics of the leg on side `side` (+1 left, -1 right): the six joint angles
/// putting the foot frame at `foot` (base frame) with orientation R_y(pitch) R_x(roll) (hip yaw
/// free, usually 0), by Newton steps on the 6 x 6 Jacobian from the sagittal solution.
/// Returns the remaining position error (m). Targets out of reach end at the closest pose the
/// iteration finds; joint limits are not applied here.
inline double leg_inverse_kinematics(const LegGeometry& g, int side, const Eigen::Vector3d& foot, double pitch,
                                     double roll, double* q, int iterations = 8) noexcept {
  const Eigen::Vector3d hip(0, side * g.hip_offset_y, -g.hip_drop);
  const Eigen::Vector3d d = foot - hip;
  const double phi = std::atan2(d.y(), -d.z());
  const double len = std::sqrt(d.y() * d.y() + d.z() * d.z());
  leg_inverse_kinematics_sagittal(g, foot.x(), -g.hip_drop - len, pitch, q);
  q[1] = phi;
  q[5] = roll - phi;
  const Eigen::Matrix3d Rt = detail::rot_y(pitch) * detail::rot_x(roll);
  LegFrames f;
  double err = 0;
  for (int it = 0; it < iterations; ++it) {
    leg_forward_kinematics(g, side, q, f);
    Eigen::Matrix<double, 6, 1> e;
    e.head<3>() = foot - f.foot;
    const Eigen::AngleAxisd aa(Rt * f.foot_rotation.transpose());
    e.tail<3>() = aa.axis() * aa.angle();
    err = e.head<3>().norm();
    if (err < 1e-7 && aa.angle() < 1e-6) break;
    const Eigen::Matrix<double, 6, 6> J = foot_jacobian(f);
    const Eigen::Matrix<double, 6, 6> A = J.transpose() * J + 1e-6 * Eigen::Matrix<double, 6, 6>::Identity();
    const Eigen::Matrix<double, 6, 1> dq = A.partialPivLu().solve(J.transpose() * e);
    for (int i = 0; i < 6; ++i) q[i] += std::clamp(dq(i), -0.5, 0.5);
  }
  return err;
}

}  // namespace cmoe
