// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// A G1-like 12-DoF leg model for MuJoCo, written as MJCF from the same numbers the kinematic
/// harness uses: the robot description's joints (names, order, limits, efforts) and the leg
/// geometry (`LegGeometry`: hip offsets, segment lengths, sole points), so that MuJoCo's forward
/// kinematics equals `leg_forward_kinematics` (tested). Primitive geoms only; the file loads in
/// MuJoCo 2.2.2 (Debian's libmujoco-dev) and in 3.x (no attribute of either's alone is used).
///
/// Bodies and joints, per side (left, then right), each joint a hinge in its body's frame:
///
///   pelvis (free joint; one sphere, the harness's pelvis radius; IMU site at its origin)
///     <side>_hip_pitch_link   at (0, +-hip_offset_y, -hip_drop), axis y
///       <side>_hip_roll_link  at (0, 0, -hip_chain_drop), axis x
///         <side>_hip_yaw_link axis z; the thigh capsule down to the knee
///           <side>_knee_link  at (0, 0, -thigh_length), axis y; the shank capsule (upper 2/3)
///             <side>_ankle_pitch_link at (0, 0, -shank_length), axis y
///               <side>_ankle_roll_link at (0, 0, -ankle_length), axis x; four sole spheres
///                 whose lowest points are the description's sole points
///
/// Masses: approximately the G1's links (1.35, 1.52, 1.70, 1.93, 0.074, 0.61 kg from hip pitch to
/// ankle roll); the pelvis carries the rest of the description's mass (torso and arms folded in)
/// with its centre of mass at the pelvis origin, as the harness assumes. Inertias are those of
/// solid cylinders and boxes of the links' sizes. Robot geoms collide with the terrain only.
///
/// The terrain: the heightfield as an MJCF `hfield` of the same cells (MuJoCo scales its data
/// to [0, 1] x the elevation range: `mujoco_hfield_data` gives the values to copy into the
/// loaded model), or a plane at z = 0 when there is none. MuJoCo triangulates each cell for
/// collision where the harness reads it bilinearly; both agree at the cell corners and on
/// planes, and differ by at most the cell's non-planarity elsewhere.

#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/robot/description.hpp"
#include "cmoe/sim/leg_kinematics.hpp"
#include "cmoe/terrain/heightfield.hpp"

#include <algorithm>  // max, min
#include <array>      // array
#include <cmath>      // isfinite
#include <cstdio>     // snprintf
#include <string>     // string
#include <vector>     // vector

namespace cmoe {

/// What the generated model leaves open.
struct MujocoModelConfig {
  double timestep = 0.001;        ///< MuJoCo's step (s); the adapter steps it `substeps` times per physics step
  double friction = 1.0;          ///< sliding friction of every contact
  double armature = 0.01;         ///< reflected rotor inertia per joint (kg m^2)
  double joint_damping = 0.0;     ///< passive viscous damping per joint (N m s / rad)
  double sole_radius = 0.005;     ///< the sole spheres (m)
  double pelvis_radius = 0.08;    ///< collision sphere of the pelvis (m; the harness's)
  double thigh_radius = 0.05;     ///< thigh capsule (m; the harness's)
  double shank_radius = 0.035;    ///< shank capsule (m; the harness's)
  double base_depth = 1.0;        ///< the heightfield's solid part below its lowest cell (m)
  Index njmax = 600, nconmax = 150;  ///< constraint and contact capacity (MuJoCo 2.x sizes)
};

inline Status validate(const MujocoModelConfig& c) {
  auto bad = [](const char* f, const char* range, double v) {
    return make_error(ErrorCode::OutOfRange, f, range, std::to_string(v), "MujocoModelConfig");
  };
  if (!(c.timestep > 0 && c.timestep <= 0.01)) return bad("timestep", "in (0, 0.01] s", c.timestep);
  if (!(c.friction > 0 && c.friction <= 10)) return bad("friction", "in (0, 10]", c.friction);
  if (!(c.armature >= 0 && c.armature <= 1)) return bad("armature", "in [0, 1]", c.armature);
  if (!(c.joint_damping >= 0 && c.joint_damping <= 100)) return bad("joint_damping", "in [0, 100]", c.joint_damping);
  for (double r : {c.sole_radius, c.pelvis_radius, c.thigh_radius, c.shank_radius})
    if (!(r > 0 && r <= 0.5)) return bad("radius", "in (0, 0.5] m", r);
  if (!(c.base_depth > 0 && c.base_depth <= 100)) return bad("base_depth", "in (0, 100] m", c.base_depth);
  if (c.njmax < 10 || c.njmax > 100000) return bad("njmax", "in [10, 100000]", static_cast<double>(c.njmax));
  if (c.nconmax < 10 || c.nconmax > 100000) return bad("nconmax", "in [10, 100000]", static_cast<double>(c.nconmax));
  return {};
}

/// The heightfield's placement and scaling as MuJoCo takes it.
struct MujocoHfield {
  Index nrow = 0, ncol = 0;          ///< rows along y, columns along x
  double radius_x = 0, radius_y = 0;  ///< half extents (m)
  double elevation = 0, base = 0;     ///< data in [0, 1] times elevation, above the geom's z
  double x = 0, y = 0, z = 0;         ///< the geom's position (the field's centre, its lowest height)
};

/// MuJoCo's view of `h`: rows are y, columns x, the centre of the cell grid at (x, y), heights
/// above z = min height. A flat field gets a tiny elevation (MuJoCo needs a positive one).
inline MujocoHfield mujoco_hfield(const Heightfield& h, double base_depth = 1.0) {
  MujocoHfield f;
  f.ncol = h.nx();
  f.nrow = h.ny();
  f.radius_x = 0.5 * static_cast<double>(h.nx() - 1) * h.horizontal_scale;
  f.radius_y = 0.5 * static_cast<double>(h.ny() - 1) * h.horizontal_scale;
  f.x = h.origin_x + f.radius_x;
  f.y = h.origin_y + f.radius_y;
  const double lo = static_cast<double>(h.heights.minCoeff()), hi = static_cast<double>(h.heights.maxCoeff());
  f.z = lo;
  f.elevation = std::max(hi - lo, 1e-4);
  f.base = base_depth;
  return f;
}

/// The values for the loaded model's `hfield_data` (row-major, row = y): the heightfield's
/// column-major storage, scaled to [0, 1].
inline std::vector<float> mujoco_hfield_data(const Heightfield& h, const MujocoHfield& f) {
  std::vector<float> d(static_cast<std::size_t>(h.heights.size()));
  const float* H = h.heights.data();  // column j (y) holds the cells along x: index j nx + i
  for (std::size_t k = 0; k < d.size(); ++k)
    d[k] = static_cast<float>(std::clamp((static_cast<double>(H[k]) - f.z) / f.elevation, 0.0, 1.0));
  return d;
}

namespace detail {
inline std::string mj_num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}
inline std::string mj_vec(double a, double b, double c) { return mj_num(a) + " " + mj_num(b) + " " + mj_num(c); }
// mass and diagonal inertia of a solid cylinder (radius r, length L, axis z) centred at `com`
inline std::string mj_cylinder_inertial(double m, double r, double L, double cx, double cy, double cz) {
  const double ixy = m * (3 * r * r + L * L) / 12.0, iz = 0.5 * m * r * r;
  return "<inertial pos=\"" + mj_vec(cx, cy, cz) + "\" mass=\"" + mj_num(m) + "\" diaginertia=\"" + mj_vec(ixy, ixy, iz) +
         "\"/>";
}
inline std::string mj_box_inertial(double m, double a, double b, double c, double cx, double cy, double cz) {
  return "<inertial pos=\"" + mj_vec(cx, cy, cz) + "\" mass=\"" + mj_num(m) + "\" diaginertia=\"" +
         mj_vec(m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12) + "\"/>";
}
}  // namespace detail

/// The approximate G1 link masses from hip pitch to ankle roll (kg).
inline std::array<double, 6> g1_leg_link_masses() { return {1.35, 1.52, 1.702, 1.932, 0.074, 0.608}; }

/// The MJCF text of the leg model for robot `r` (12 joints in the G1's order: per side hip
/// pitch, roll, yaw, knee, ankle pitch, roll; left first) with geometry `g`, on `terrain`
/// (null: a plane at z = 0). The hfield's data is not in the text: copy `mujoco_hfield_data`
/// into the loaded model. Errors name what the description lacks.
inline Result<std::string> g1_legs_mjcf(const RobotDescription& r, const LegGeometry& g, const MujocoModelConfig& c,
                                        const Heightfield* terrain) {
  if (Status s = validate(c); !s) return s.error();
  if (Status s = validate(r); !s) return s.error();
  if (r.n_joints() != 12 || r.feet.size() != 2)
    return make_error(ErrorCode::InvalidArgument, "robot", "12 joints and 2 feet (the G1's legs)",
                      std::to_string(r.n_joints()) + " joints, " + std::to_string(r.feet.size()) + " feet");
  static const char* kinds[] = {"hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll"};
  for (Index i = 0; i < 12; ++i) {
    const std::string& n = r.joints[static_cast<std::size_t>(i)].name;
    if (n.find(kinds[i % 6]) == std::string::npos || n.find(i < 6 ? "left" : "right") == std::string::npos)
      return make_error(ErrorCode::InvalidArgument, "robot/joints[" + std::to_string(i) + "]",
                        std::string(i < 6 ? "left" : "right") + " " + kinds[i % 6], n);
  }
  const std::array<double, 6> lm = g1_leg_link_masses();
  double legs = 0;
  for (double m : lm) legs += 2 * m;
  const double pelvis_mass = r.mass - legs;
  if (!(pelvis_mass >= 1.0))
    return make_error(ErrorCode::OutOfRange, "robot/mass", "at least the legs' " + detail::mj_num(legs) + " kg + 1",
                      detail::mj_num(r.mass));
  if (terrain) {
    if (Status s = validate(*terrain); !s) return s.error();
  }
  using detail::mj_num;
  using detail::mj_vec;
  std::string x;
  x += "<mujoco model=\"cmoe_g1_legs\">\n";
  x += "  <compiler angle=\"radian\" inertiafromgeom=\"false\"/>\n";
  x += "  <option timestep=\"" + mj_num(c.timestep) + "\" gravity=\"0 0 -9.81\"/>\n";
  x += "  <size njmax=\"" + std::to_string(c.njmax) + "\" nconmax=\"" + std::to_string(c.nconmax) + "\"/>\n";
  x += "  <default>\n";
  x += "    <joint limited=\"true\" armature=\"" + mj_num(c.armature) + "\" damping=\"" + mj_num(c.joint_damping) + "\"/>\n";
  x += "    <geom contype=\"2\" conaffinity=\"1\" condim=\"3\" friction=\"" + mj_num(c.friction) + " 0.005 0.0001\"/>\n";
  x += "    <motor ctrllimited=\"true\"/>\n";
  x += "  </default>\n";
  MujocoHfield hf;
  if (terrain) {
    hf = mujoco_hfield(*terrain, c.base_depth);
    x += "  <asset>\n    <hfield name=\"terrain\" nrow=\"" + std::to_string(hf.nrow) + "\" ncol=\"" + std::to_string(hf.ncol) +
         "\" size=\"" + mj_num(hf.radius_x) + " " + mj_num(hf.radius_y) + " " + mj_num(hf.elevation) + " " + mj_num(hf.base) +
         "\"/>\n  </asset>\n";
  }
  x += "  <worldbody>\n";
  if (terrain)
    x += "    <geom name=\"terrain\" type=\"hfield\" hfield=\"terrain\" pos=\"" + mj_vec(hf.x, hf.y, hf.z) +
         "\" contype=\"1\" conaffinity=\"2\"/>\n";
  else
    x += "    <geom name=\"terrain\" type=\"plane\" size=\"0 0 1\" contype=\"1\" conaffinity=\"2\"/>\n";
  x += "    <body name=\"pelvis\" pos=\"0 0 1\">\n";
  x += "      <freejoint name=\"floating_base\"/>\n";
  x += "      " + detail::mj_box_inertial(pelvis_mass, 0.2, 0.3, 0.45, 0, 0, 0) + "\n";
  x += "      <geom name=\"pelvis\" type=\"sphere\" size=\"" + mj_num(c.pelvis_radius) + "\"/>\n";
  x += "      <site name=\"imu\" pos=\"0 0 0\"/>\n";
  const double depth = -g.sole_points[0].z();  // the sole below the foot frame
  for (int side = 0; side < 2; ++side) {
    const std::string s = side == 0 ? "left" : "right";
    const double sy = side == 0 ? 1.0 : -1.0;
    auto joint = [&](int k, const char* axis) {
      const JointSpec& j = r.joints[static_cast<std::size_t>(6 * side + k)];
      return "<joint name=\"" + j.name + "\" axis=\"" + axis + "\" range=\"" + mj_num(j.lower) + " " + mj_num(j.upper) + "\"/>";
    };
    std::string ind = "      ";
    x += ind + "<body name=\"" + s + "_hip_pitch_link\" pos=\"" + mj_vec(0, sy * g.hip_offset_y, -g.hip_drop) + "\">\n";
    x += ind + "  " + joint(0, "0 1 0") + "\n";
    x += ind + "  " + detail::mj_cylinder_inertial(lm[0], 0.05, 0.06, 0, 0, -0.5 * g.hip_chain_drop) + "\n";
    x += ind + "  <body name=\"" + s + "_hip_roll_link\" pos=\"" + mj_vec(0, 0, -g.hip_chain_drop) + "\">\n";
    x += ind + "    " + joint(1, "1 0 0") + "\n";
    x += ind + "    " + detail::mj_cylinder_inertial(lm[1], 0.05, 0.08, 0, 0, -0.04) + "\n";
    x += ind + "    <body name=\"" + s + "_hip_yaw_link\" pos=\"0 0 0\">\n";
    x += ind + "      " + joint(2, "0 0 1") + "\n";
    x += ind + "      " + detail::mj_cylinder_inertial(lm[2], 0.05, g.thigh_length, 0, 0, -0.5 * g.thigh_length) + "\n";
    x += ind + "      <geom name=\"" + s + "_thigh\" type=\"capsule\" fromto=\"0 0 " + mj_num(-0.2 * g.thigh_length) + " 0 0 " +
         mj_num(-g.thigh_length) + "\" size=\"" + mj_num(c.thigh_radius) + "\"/>\n";
    x += ind + "      <body name=\"" + s + "_knee_link\" pos=\"" + mj_vec(0, 0, -g.thigh_length) + "\">\n";
    x += ind + "        " + joint(3, "0 1 0") + "\n";
    x += ind + "        " + detail::mj_cylinder_inertial(lm[3], 0.04, g.shank_length, 0, 0, -0.4 * g.shank_length) + "\n";
    x += ind + "        <geom name=\"" + s + "_shank\" type=\"capsule\" fromto=\"0 0 0 0 0 " + mj_num(-0.6 * g.shank_length) +
         "\" size=\"" + mj_num(c.shank_radius) + "\"/>\n";
    x += ind + "        <body name=\"" + s + "_ankle_pitch_link\" pos=\"" + mj_vec(0, 0, -g.shank_length) + "\">\n";
    x += ind + "          " + joint(4, "0 1 0") + "\n";
    x += ind + "          " + detail::mj_cylinder_inertial(lm[4], 0.02, 0.02, 0, 0, -0.5 * g.ankle_length) + "\n";
    x += ind + "          <body name=\"" + s + "_ankle_roll_link\" pos=\"" + mj_vec(0, 0, -g.ankle_length) + "\">\n";
    x += ind + "            " + joint(5, "1 0 0") + "\n";
    const double fx0 = std::min(g.sole_points[0].x(), g.sole_points[2].x()), fx1 = std::max(g.sole_points[0].x(), g.sole_points[2].x());
    x += ind + "            " + detail::mj_box_inertial(lm[5], fx1 - fx0 + 0.03, 0.07, depth, 0.5 * (fx0 + fx1), 0, -0.5 * depth) + "\n";
    for (std::size_t k = 0; k < 4; ++k) {
      const Eigen::Vector3d& p = g.sole_points[k];
      x += ind + "            <geom name=\"" + s + "_sole_" + std::to_string(k) + "\" type=\"sphere\" size=\"" + mj_num(c.sole_radius) +
           "\" pos=\"" + mj_vec(p.x(), p.y(), p.z() + c.sole_radius) + "\"/>\n";
    }
    x += ind + "          </body>\n" + ind + "        </body>\n" + ind + "      </body>\n" + ind + "    </body>\n" + ind +
         "  </body>\n" + ind + "</body>\n";
  }
  x += "    </body>\n  </worldbody>\n";
  x += "  <actuator>\n";
  for (const JointSpec& j : r.joints)
    x += "    <motor name=\"" + j.name + "\" joint=\"" + j.name + "\" gear=\"1\" ctrlrange=\"" + mj_num(-j.effort_limit) + " " +
         mj_num(j.effort_limit) + "\"/>\n";
  x += "  </actuator>\n";
  x += "  <sensor>\n    <gyro name=\"imu_gyro\" site=\"imu\"/>\n    <accelerometer name=\"imu_accel\" site=\"imu\"/>\n  </sensor>\n";
  x += "</mujoco>\n";
  return x;
}

}  // namespace cmoe
