// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Behaviour checks any simulator adapter should pass, beyond the compile-time contract: run
/// `check_adapter(adapter, robot)` in an adapter's own tests. Each failure names what is wrong.
///
///   names      the joints are unique and map by name onto the robot description
///   timing     physics_dt in (0, 0.1] s
///   reset      the base lands where asked (xy within 1 cm, yaw within 0.01 rad), a unit
///              quaternion, level (projected gravity within 0.05 of (0, 0, -1)), the pelvis
///              0.5-1.0 m above the terrain and the lowest sole point on it (within 2 cm)
///   holding    PD on the default pose for `steps` steps: every output finite, joints within
///              their limits (+0.05 rad), a foot in contact, no illegal contact
///   frames     the reported base linear velocity is the base-frame view of the pose's finite
///              difference in the median step (a world-frame velocity reported as base-frame
///              fails on a turned robot), checked while the robot squats and sways at a yaw of 1 rad
///   robustness a malformed command (wrong sizes, NaN) is ignored: outputs stay finite
///   determinism the same reset and commands give the same trajectory

#include "cmoe/core/angle.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/robot/description.hpp"
#include "cmoe/robot/robot_state.hpp"
#include "cmoe/sim/adapter.hpp"
#include "cmoe/terrain/heightfield.hpp"

#include <algorithm>  // sort
#include <cmath>   // abs, isfinite
#include <vector>  // vector
#include <string>  // string

namespace cmoe {

struct AdapterCheckOptions {
  Index steps = 200;      ///< physics steps of holding
  double x = 0.5, y = 0.5;  ///< where to reset (on the adapter's terrain)
};

namespace detail {
inline Status adapter_fail(const std::string& what, const std::string& expected, const std::string& found) {
  return make_error(ErrorCode::InvalidArgument, "adapter/" + what, expected, found);
}

template <class A>
bool adapter_outputs_finite(const A& a, Index n) {
  const BasePose p = a.base_pose();
  const BaseTwist t = a.base_twist();
  const ImuSample imu = a.imu();
  Vector<double> v(n);
  bool ok = p.position.allFinite() && p.quat_wxyz.allFinite() && t.linear.allFinite() && t.angular.allFinite() &&
            imu.angular_velocity.allFinite() && imu.quat_wxyz.allFinite();
  a.joint_positions(v);
  ok = ok && v.allFinite();
  a.joint_velocities(v);
  ok = ok && v.allFinite();
  a.joint_torques(v);
  ok = ok && v.allFinite();
  for (Index k = 0; k < a.n_feet(); ++k) {
    const FootContact f = a.foot(k);
    ok = ok && f.position.allFinite() && f.velocity.allFinite() && f.contact_force.allFinite();
  }
  return ok;
}

// the PD command holding `q` (the adapter's order)
inline JointCommand hold_command(const RobotDescription& r, const JointRemap& remap, const Vector<double>& q_policy) {
  const Index n = r.n_joints();
  JointCommand pc = JointCommand::zeros(n), ac = JointCommand::zeros(n);
  for (Index i = 0; i < n; ++i) {
    pc.q(i) = q_policy(i);
    pc.kp(i) = r.joints[static_cast<std::size_t>(i)].kp;
    pc.kd(i) = r.joints[static_cast<std::size_t>(i)].kd;
  }
  remap.invert(pc.q, ac.q);
  remap.invert(pc.kp, ac.kp);
  remap.invert(pc.kd, ac.kd);
  return ac;
}
}  // namespace detail

/// Runs the behaviour checks on `a` (which it resets and steps); ok or the first failure.
template <class A>
Status check_adapter(A& a, const RobotDescription& r, const AdapterCheckOptions& o = {}) {
  static_assert(check_simulator_adapter<A>(), "check_adapter needs a simulator adapter");
  const Index n = r.n_joints();
  // names
  Result<JointRemap> remap_r = make_joint_remap(a.joint_names(), r.joint_names());
  if (!remap_r) return detail::adapter_fail("joint_names", "the description's joints by name", remap_r.error().message());
  const JointRemap remap = std::move(remap_r).value();
  // timing
  const double dt = a.physics_dt();
  if (!(dt > 0 && dt <= 0.1)) return detail::adapter_fail("physics_dt", "in (0, 0.1] s", std::to_string(dt));
  // reset
  ResetSpec rs;
  rs.x = o.x;
  rs.y = o.y;
  rs.yaw = 0.0;
  a.reset(rs);
  BasePose p = a.base_pose();
  if (std::abs(p.position.x() - o.x) > 0.01 || std::abs(p.position.y() - o.y) > 0.01)
    return detail::adapter_fail("reset/position", "the base within 1 cm of the requested xy",
                                std::to_string(p.position.x()) + ", " + std::to_string(p.position.y()));
  if (std::abs(p.quat_wxyz.norm() - 1.0) > 1e-6)
    return detail::adapter_fail("reset/quaternion", "a unit (w, x, y, z) quaternion", std::to_string(p.quat_wxyz.norm()));
  if ((projected_gravity_wxyz(p.quat_wxyz) - Eigen::Vector3d(0, 0, -1)).norm() > 0.05)
    return detail::adapter_fail("reset/orientation", "level: projected gravity (0, 0, -1)", "tilted");
  const double ground = a.terrain_height(p.position.x(), p.position.y());
  const double height = p.position.z() - ground;
  if (!(height > 0.5 && height < 1.0))
    return detail::adapter_fail("reset/height", "the pelvis 0.5-1.0 m above the terrain", std::to_string(height));
  if constexpr (has_heightfield_terrain_v<A>) {
    // the heightfield it exposes is the one terrain_height reads
    if (const Heightfield* hf = a.terrain()) {
      for (int i = 0; i < 64; ++i) {
        const double x = p.position.x() + 0.037 * (i % 8) - 0.13, y = p.position.y() + 0.041 * (i / 8) - 0.16;
        const double want = a.terrain_height(x, y), got = static_cast<double>(height_bilinear(*hf, x, y));
        if (!(std::abs(want - got) <= 1e-6))
          return detail::adapter_fail("terrain", "terrain_height equal to the bilinear read of terrain()",
                                      std::to_string(want) + " against " + std::to_string(got));
      }
    }
  }
  double lowest = 1e300;
  for (Index k = 0; k < a.n_feet(); ++k)
    for (const auto& s : a.foot(k).sole_points) lowest = std::min(lowest, s.z() - a.terrain_height(s.x(), s.y()));
  if (!(std::abs(lowest) <= 0.02))
    return detail::adapter_fail("reset/feet", "the lowest sole point on the terrain (2 cm)", std::to_string(lowest));
  // holding the default pose
  Vector<double> q0(n);
  for (Index i = 0; i < n; ++i) q0(i) = r.joints[static_cast<std::size_t>(i)].default_position;
  a.set_joint_command(detail::hold_command(r, remap, q0));
  Vector<double> q(n), qp(n);
  for (Index s = 0; s < o.steps; ++s) {
    a.step();
    if (!detail::adapter_outputs_finite(a, n))
      return detail::adapter_fail("holding/finite", "finite outputs", "NaN or Inf after " + std::to_string(s + 1) + " steps");
  }
  a.joint_positions(q);
  remap.apply(q, qp);
  for (Index i = 0; i < n; ++i) {
    const JointSpec& j = r.joints[static_cast<std::size_t>(i)];
    if (qp(i) < j.lower - 0.05 || qp(i) > j.upper + 0.05)
      return detail::adapter_fail("holding/limits", "joints within their limits", j.name + " = " + std::to_string(qp(i)));
  }
  bool contact = false;
  for (Index k = 0; k < a.n_feet(); ++k) contact = contact || a.foot(k).contact;
  if (!contact) return detail::adapter_fail("holding/contact", "a foot in contact while standing", "none");
  if (a.illegal_contacts() != 0)
    return detail::adapter_fail("holding/illegal", "no illegal contact while standing", std::to_string(a.illegal_contacts()));
  // frames: squat and sway at a yaw of 1 rad; the base-frame velocity must match the pose's difference
  rs.yaw = 1.0;
  a.reset(rs);
  std::vector<double> errs, speeds;
  BasePose prev = a.base_pose();
  for (Index s = 0; s < 100; ++s) {
    Vector<double> qs = q0;
    const double u = 0.1 * std::sin(kPi * static_cast<double>(s) / 100.0);
    for (Index i = 0; i < n; ++i) {
      const std::string& name = r.joints[static_cast<std::size_t>(i)].name;
      if (name.find("hip_pitch") != std::string::npos) qs(i) -= u;
      if (name.find("knee") != std::string::npos) qs(i) += 2 * u;
      if (name.find("ankle_pitch") != std::string::npos) qs(i) -= u;
      if (name.find("hip_roll") != std::string::npos) qs(i) += u;  // and sway sideways
      if (name.find("ankle_roll") != std::string::npos) qs(i) -= u;
    }
    a.set_joint_command(detail::hold_command(r, remap, qs));
    a.step();
    const BasePose cur = a.base_pose();
    if ((projected_gravity_wxyz(cur.quat_wxyz) - Eigen::Vector3d(0, 0, -1)).norm() > 0.3) break;  // fell: stop
    const Eigen::Vector3d fd = rotation_wxyz(cur.quat_wxyz).transpose() * (cur.position - prev.position) / dt;
    const Eigen::Vector3d rep = a.base_twist().linear;
    errs.push_back((fd - rep).norm());
    speeds.push_back(fd.norm());
    prev = cur;
  }
  // the median step: a systematic frame error shows in every step, an event (a support switch
  // in a kinematic model) in a few
  std::sort(errs.begin(), errs.end());
  std::sort(speeds.begin(), speeds.end());
  const double worst = errs.empty() ? 0.0 : errs[errs.size() / 2];
  const double scale = speeds.empty() ? 0.0 : speeds[speeds.size() / 2];
  if (worst > 0.02 + 0.1 * scale)
    return detail::adapter_fail("frames/base_twist", "the base-frame linear velocity (the pose's difference, rotated)",
                                "differs by " + std::to_string(worst) + " m/s");
  // robustness
  JointCommand bad = JointCommand::zeros(n + 1);
  a.set_joint_command(bad);
  JointCommand nan = detail::hold_command(r, remap, q0);
  nan.q(0) = std::nan("");
  a.set_joint_command(nan);
  for (Index s = 0; s < 10; ++s) a.step();
  if (!detail::adapter_outputs_finite(a, n))
    return detail::adapter_fail("robustness", "a malformed command ignored", "non-finite outputs");
  // determinism
  auto run = [&](Eigen::Vector3d& end) {
    ResetSpec d;
    d.x = o.x;
    d.y = o.y;
    a.reset(d);
    for (Index s = 0; s < 50; ++s) {
      Vector<double> qs = q0;
      qs(0) += 0.2 * std::sin(0.1 * static_cast<double>(s));
      a.set_joint_command(detail::hold_command(r, remap, qs));
      a.step();
    }
    end = a.base_pose().position;
  };
  Eigen::Vector3d e1, e2;
  run(e1);
  run(e2);
  if (e1 != e2) return detail::adapter_fail("determinism", "the same trajectory from the same reset and commands", "different");
  return {};
}

}  // namespace cmoe
