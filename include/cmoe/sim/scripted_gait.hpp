// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// A scripted walking controller for a simulator whose model it can read (`is_gait_model_v`:
/// the kinematic harness, and MuJoCo through its adapter): it shows that the harness can be
/// walked by a controller that knows its model, it is the controller both simulators run for
/// the sim-to-sim comparison, and it is the flat-ground gait of the harness's
/// credibility tests (a gait that walks on rough ground but does not look at the terrain, so
/// stairs, gaps and hurdles stop it).
///
/// It walks the way the harness's tipping model allows without balance feedback:
///   - single support: the pelvis moves at constant velocity (no horizontal acceleration, so
///     the zero-moment point is the CoM's ground projection) across a window of the stance
///     foot ([window_back, window_front] of its foot frame, inside the support polygon);
///     sideways it is held `inset` inside the stance foot;
///   - double support (quasi-static in the harness): the pelvis changes speed and shifts
///     sideways onto the next stance foot, along quintics with no acceleration at the ends;
///   - the pelvis height is `base_height` above the levels the feet stand on, lowered where
///     a foot would be out of reach, and blended into each new phase;
///   - the swing foot rises by `clearance` over the levels it left and aims for, moves over,
///     slows down `kApproach` above its foothold and comes down slowly until it touches
///     (touching down fast would carry the leg's momentum into the support); a foot behind
///     the body that the ankle cannot keep level lifts its heel.
/// Joint targets come from the legs' inverse kinematics (sim/leg_kinematics.hpp) at every
/// physics step: the grounded legs from the planned pelvis to their pinned feet, the swing leg
/// from the pelvis as it is to its target in the world. Targets one physics step before and
/// after give their rates and accelerations; they are tracked by computed torque with the
/// harness's own joint-space model (H q'' + gravity's load), as torque commands with the PD
/// gains off. It reads the harness's model, its feet, and the ground height under a foot where
/// it is put down; never the terrain in between or ahead (unless terrain-aware).
///
/// With `terrain_aware` it also looks at the ground: the foothold is the nearest to the nominal
/// step (within [min_step, max_step]) whose sole and a margin around it rest on level ground,
/// the swing clears the highest ground along its path (up before over, the rise and the
/// descent at `lift_speed`: a rear leg lifting its foot up a stair is nearly straight, and a
/// fast rise asks its knee for more than it can track), the foot lands in the plane of a
/// slope, and double support is crossed at least at the gait's speed. terrain_aware_gait() is
/// the configuration the benchmark runs.
///
/// Stated limits: no balance feedback (a tilt is left to the harness's ankle strategy), no
/// turning; it walks the runways' rough ground (both modes), slopes and stairs up (aware, one
/// foot on each tread), not stairs down, gaps or hurdles (steps beyond the legs' reach with a
/// flat stance foot, a stance knee beyond its range; docs/results.md).

#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/robot/robot_state.hpp"
#include "cmoe/sim/adapter.hpp"
#include "cmoe/robot/description.hpp"
#include "cmoe/sim/leg_kinematics.hpp"

CMOE_EIGEN_INCLUDE_BEGIN  // GCC bug 105593, see core/types.hpp
#include <Eigen/Core>
#include <Eigen/Geometry>
CMOE_EIGEN_INCLUDE_END

#include <algorithm>  // clamp, max, min
#include <array>      // array
#include <cmath>      // cos, sin, sqrt, atan2
#include <string>     // to_string
#include <type_traits>  // void_t, bool_constant
#include <utility>    // pair, swap

namespace cmoe {

struct ScriptedGaitConfig {
  double speed = 0.5;          ///< forward speed (m/s)
  double step_length = 0.20;   ///< nominal step, foothold to foothold (m): longer puts the rear
                               ///< ankle at its limit late in double support
  double step_width = 0.18;    ///< lateral distance between the feet (m)
  double base_height = 0.74;   ///< pelvis above the level the feet stand on (m)
  double leg_reach = 0.60;     ///< hip to ankle at most (m): the pelvis comes down to it (a
                               ///< straighter rear leg keeps its ankle in range)
  double clearance = 0.07;     ///< swing sole above the levels it left and aims for (m)
  double window_back = -0.04;  ///< the pelvis's range over the stance foot frame in single
  double window_front = 0.11;  ///< support, along the heading (m)
  double inset = 0.045;        ///< the pelvis's lateral distance inside the stance foot (m)
  double min_swing_time = 0.25;      ///< s
  double swing_speed = 2.4;          ///< average swing-foot speed at most (m/s)
  double lift_speed = 1.8;           ///< aware: the swing's average vertical speed at most (m/s)
  double min_double_support = 0.10;  ///< s
  double speed_step = 0.2;           ///< the speed grows by at most this per step (m/s)
  double tracking_bandwidth = 40.0;  ///< joint tracking (rad/s), see track()
  /// Terrain-aware: footholds searched for level ground near the nominal step, the swing
  /// clearing the highest ground along its path, the foot landing in the plane of a slope.
  /// Off: the flat-ground gait (nominal footholds, clearance over the two footholds only).
  bool terrain_aware = false;
  /// The reactive gait's own terrain-aware pieces (sim/reactive_gait.hpp: level footholds clear
  /// of edges, a swing over the ground on its way, steps up taken low); the scripted gait does
  /// not read it, and the reactive gait does not read terrain_aware. Off: the flat-ground
  /// reactive gait, whose labels made the shipped DAgger policy. By name, 0 or 1.
  bool reactive_aware = false;
  double min_step = 0.08;         ///< the aware search's step range, foothold to foothold (m):
  double max_step = 0.32;         ///< up to a 0.30 m stair tread (one foot on each tread)
  double level_tolerance = 0.03;  ///< ground under a foothold's sole spread at most this (m)
  /// A swing foot still on the ground at this share of its swing holds the swing's clock, and
  /// the pelvis's plan with it, until the foot lifts: the stepping phase then follows the feet
  /// (a robot that does not lift the foot is asked to lift the same foot until it does). 0, the
  /// default: the clock runs on, and past half the swing a foot that never lifted counts as
  /// landed where it stands, so the phase moves on to the other foot whether the robot stepped
  /// or not (unlifted_landings()). A gait that drives the robot itself lifts its feet in time.
  double lift_wait = 0.0;
  /// Reactive gait: before its landing phase the swing sole stays at least this far above the
  /// highest ground under it (m), so that over a crest it does not come down on the ground it
  /// leaves on its way to a lower foothold (it did, a short step, on the slope's way down). On
  /// flat ground the descent ends at about that height anyway, so it acts where the ground under
  /// the foot is higher than the foothold. 0: off, the descent aims at the foothold's level
  /// wherever the foot is.
  double swing_floor = 0.02;
  /// Reactive gait, reactive_aware: where no level foothold lies within [min_step, max_step] of
  /// the stance foot, the search goes on up to this far beyond max_step before it settles for
  /// the most level foothold in range (m). Before a riser the most level foothold in range is
  /// one that straddles it, the toes on the tread's edge, from which the next step up tips the
  /// robot back; a little more reach puts the foot on the tread instead. 0, the default: off
  /// (the labels of the chains in docs/results.md).
  double step_extension = 0.0;
};

inline Status validate(const ScriptedGaitConfig& c) {
  for (const auto& [n, v] : {std::pair<const char*, double>{"speed", c.speed},
                             {"step_length", c.step_length},
                             {"step_width", c.step_width},
                             {"base_height", c.base_height},
                             {"leg_reach", c.leg_reach},
                             {"clearance", c.clearance},
                             {"min_swing_time", c.min_swing_time},
                             {"swing_speed", c.swing_speed},
                             {"lift_speed", c.lift_speed},
                             {"min_double_support", c.min_double_support},
                             {"speed_step", c.speed_step},
                             {"tracking_bandwidth", c.tracking_bandwidth}})
    if (!(v > 0 && v < 100)) return make_error(ErrorCode::OutOfRange, n, "in (0, 100)", std::to_string(v));
  if (!(c.window_back < c.window_front - 0.02))
    return make_error(ErrorCode::OutOfRange, "window_back/window_front", "back < front - 0.02", "not");
  if ((c.terrain_aware || c.reactive_aware) && !(c.min_step > 0 && c.min_step <= c.step_length && c.step_length <= c.max_step && c.max_step < 0.5))
    return make_error(ErrorCode::OutOfRange, "min_step/max_step", "0 < min_step <= step_length <= max_step < 0.5", "not");
  if ((c.terrain_aware || c.reactive_aware) && !(c.level_tolerance > 0 && c.level_tolerance < 0.2))
    return make_error(ErrorCode::OutOfRange, "level_tolerance", "in (0, 0.2)", std::to_string(c.level_tolerance));
  if (!(c.lift_wait >= 0 && c.lift_wait < 0.5))
    return make_error(ErrorCode::OutOfRange, "lift_wait", "in [0, 0.5)", std::to_string(c.lift_wait));
  if (!(c.swing_floor >= 0 && c.swing_floor < c.clearance))
    return make_error(ErrorCode::OutOfRange, "swing_floor", "in [0, clearance)", std::to_string(c.swing_floor));
  if (!(c.step_extension >= 0 && c.step_extension <= 0.15))
    return make_error(ErrorCode::OutOfRange, "step_extension", "in [0, 0.15]", std::to_string(c.step_extension));
  if (!(c.inset >= 0 && c.inset < c.step_width))
    return make_error(ErrorCode::OutOfRange, "inset", "in [0, step_width)", std::to_string(c.inset));
  return {};
}

/// The gait's scalar parameters by name, for sweeps and command lines (`cmoe_benchmark --gait
/// name=value`, `cmoe_train --expert-gait name=value`): every double of ScriptedGaitConfig
/// under its own name, and reactive_aware as 0 or 1 (terrain_aware is the controller's choice,
/// not a parameter). An unknown name, or reactive_aware other than 0 or 1, is an error naming
/// what is allowed; the other values are checked with the rest by validate().
inline Status set_gait_parameter(ScriptedGaitConfig& c, const std::string& name, double value) {
  const std::pair<const char*, double*> fields[] = {{"speed", &c.speed},
                                                    {"step_length", &c.step_length},
                                                    {"step_width", &c.step_width},
                                                    {"base_height", &c.base_height},
                                                    {"leg_reach", &c.leg_reach},
                                                    {"clearance", &c.clearance},
                                                    {"window_back", &c.window_back},
                                                    {"window_front", &c.window_front},
                                                    {"inset", &c.inset},
                                                    {"min_swing_time", &c.min_swing_time},
                                                    {"swing_speed", &c.swing_speed},
                                                    {"lift_speed", &c.lift_speed},
                                                    {"min_double_support", &c.min_double_support},
                                                    {"speed_step", &c.speed_step},
                                                    {"tracking_bandwidth", &c.tracking_bandwidth},
                                                    {"min_step", &c.min_step},
                                                    {"max_step", &c.max_step},
                                                    {"level_tolerance", &c.level_tolerance},
                                                    {"lift_wait", &c.lift_wait},
                                                    {"swing_floor", &c.swing_floor},
                                                    {"step_extension", &c.step_extension}};
  if (name == "reactive_aware") {
    if (value != 0 && value != 1) return make_error(ErrorCode::OutOfRange, "reactive_aware", "0 or 1", std::to_string(value));
    c.reactive_aware = value == 1;
    return {};
  }
  std::string known;
  for (const auto& [n, field] : fields) {
    if (name == n) {
      *field = value;
      return {};
    }
    known += std::string(known.empty() ? "" : ", ") + n;
  }
  return make_error(ErrorCode::InvalidArgument, "gait parameter", "one of " + known + ", reactive_aware (0 or 1)", name);
}

/// The terrain-aware gait as the benchmark runs it (`cmoe_benchmark --controller aware`):
/// faster than the flat-ground gait's defaults, so that one step per 0.30 m stair tread covers
/// the benchmark's distance (docs/results.md).
inline ScriptedGaitConfig terrain_aware_gait() {
  ScriptedGaitConfig c;
  c.terrain_aware = true;
  c.speed = 0.7;
  c.swing_speed = 3.0;
  return c;
}

namespace detail {
template <class S, class = void>
struct is_gait_model : std::false_type {};
template <class S>
struct is_gait_model<
    S, std::void_t<decltype(static_cast<LegGeometry>(std::declval<const S&>().leg_geometry())),
                   decltype(static_cast<const RobotDescription&>(std::declval<const S&>().robot())),
                   decltype(static_cast<bool>(std::declval<const S&>().foot_pin(0, std::declval<Eigen::Vector3d&>(),
                                                                                std::declval<Eigen::Matrix3d&>()))),
                   decltype(std::declval<const S&>().joint_space_model(
                       std::declval<std::array<Eigen::Matrix<double, 6, 6>, 2>&>(), std::declval<std::array<double, 12>&>()))>>
    : std::bool_constant<is_simulator_adapter_v<S>> {};
// optional: joint_space_model(H, load, shares), the legs' shares of the weight given by the gait
template <class S, class = void>
struct has_support_model : std::false_type {};
template <class S>
struct has_support_model<S, std::void_t<decltype(std::declval<const S&>().joint_space_model(
                                std::declval<std::array<Eigen::Matrix<double, 6, 6>, 2>&>(),
                                std::declval<std::array<double, 12>&>(), std::declval<const std::array<double, 2>&>()))>>
    : std::true_type {};
}  // namespace detail

/// Whether the scripted gait can walk `S`: an adapter (sim/adapter.hpp) that also gives
///   LegGeometry leg_geometry()          the legs' kinematics (sim/leg_kinematics.hpp)
///   const RobotDescription& robot()     joint limits and efforts (the adapter's joint order)
///   bool foot_pin(int k, Vector3d& p, Matrix3d& R)
///                                       where foot k is held on the ground, if it is (a
///                                       simulator without pins returns false: the gait then
///                                       holds the foot where it is, at its foothold's height)
///   void joint_space_model(std::array<Matrix<double,6,6>,2>& H, std::array<double,12>& load)
///                                       per leg the joint-space inertia, and the joint torques
///                                       that hold the pose against gravity (the supporting
///                                       legs carrying the body): tau = H q'' + load
/// The kinematic harness and the MuJoCo adapter are both.
template <class S>
inline constexpr bool is_gait_model_v = detail::is_gait_model<S>::value;

namespace detail {
// The leg-level pieces the gaits share (this file's ScriptedGait, sim/reactive_gait.hpp's
// ReactiveGait). Positions are in the heading frame (the world turned by -yaw about z, cy and
// sy its cosine and sine).

// The ground under a sole, for the terrain-aware footholds and swings. A sole is level, its
// foot frame at heading-frame (x, y), reaching kSoleBack behind and kSoleFront ahead of it and
// kSoleHalfWidth to each side; the heading frame is the world turned by -yaw (cy, sy).
constexpr double kSoleBack = -0.05, kSoleFront = 0.12, kSoleHalfWidth = 0.025;

template <class Sim>
double heading_terrain_height(const Sim& h, double cy, double sy, double x, double y) {
  return h.terrain_height(cy * x - sy * y, sy * x + cy * y);
}

// The highest ground under the sole: over its corners (n = 2) or an n x n grid over it.
template <class Sim>
double sole_ground_level(const Sim& h, double cy, double sy, double x, double y, int n = 2) {
  double top = -1e300;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const double sx = kSoleBack + (kSoleFront - kSoleBack) * i / (n - 1);
      const double sw = -kSoleHalfWidth + 2 * kSoleHalfWidth * j / (n - 1);
      top = std::max(top, heading_terrain_height(h, cy, sy, x + sx, y + sw));
    }
  return top;
}

// The highest ground a sole passes over from a to b (the n = 3 grid every 0.02 m or closer).
template <class Sim>
double sole_path_top(const Sim& h, double cy, double sy, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const int n = std::max(2, static_cast<int>(std::ceil((b - a).head<2>().norm() / 0.02)));
  double top = -1e300;
  for (int i = 0; i <= n; ++i) {
    const double u = static_cast<double>(i) / n;
    top = std::max(top, sole_ground_level(h, cy, sy, a.x() + u * (b.x() - a.x()), a.y() + u * (b.y() - a.y()), 3));
  }
  return top;
}

// How far the ground under a sole at (x, y) departs from the plane that fits it best along the
// heading (m: twice the largest departure), over the sole and margins of kEdgeMargin behind and
// kToeMargin ahead of it (an edge there is too close); `pitch` is that plane's pitch (toe up on
// a rise: negative, as rot_y), 0 where it is steeper than atan(0.5).
constexpr double kEdgeMargin = 0.02, kToeMargin = 0.06;
template <class Sim>
double sole_ground_spread(const Sim& h, double cy, double sy, double x, double y, double& pitch) {
  constexpr int nx = 9, ny = 3;
  const double x0 = kSoleBack - kEdgeMargin, x1 = kSoleFront + kToeMargin;
  std::array<double, nx * ny> z{};
  std::array<double, nx> xs{};
  double mean_z = 0;
  for (int i = 0; i < nx; ++i) {
    xs[static_cast<std::size_t>(i)] = x0 + (x1 - x0) * i / (nx - 1);
    for (int j = 0; j < ny; ++j) {
      const double v = heading_terrain_height(h, cy, sy, x + xs[static_cast<std::size_t>(i)],
                                              y - kSoleHalfWidth + 2 * kSoleHalfWidth * j / (ny - 1));
      z[static_cast<std::size_t>(i * ny + j)] = v;
      mean_z += v;
    }
  }
  mean_z /= nx * ny;
  double mean_x = 0, sxx = 0, sxz = 0;
  for (double v : xs) mean_x += v / nx;
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j) {
      const double dx = xs[static_cast<std::size_t>(i)] - mean_x;
      sxx += dx * dx;
      sxz += dx * (z[static_cast<std::size_t>(i * ny + j)] - mean_z);
    }
  const double g = sxx > 0 ? sxz / sxx : 0.0;
  double spread = 0;
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j) {
      const double fit = mean_z + g * (xs[static_cast<std::size_t>(i)] - mean_x);
      spread = std::max(spread, std::abs(z[static_cast<std::size_t>(i * ny + j)] - fit));
    }
  pitch = std::abs(g) < 0.5 ? -std::atan(g) : 0.0;
  return 2 * spread;
}

// The foothold along the heading nearest to the nominal x, within [lo, hi], whose sole rests on
// level ground (spread within `tolerance`), searched every kSearchSpacing; failing that the most
// level one. `pitch`: the ground's pitch there.
constexpr double kSearchSpacing = 0.01;
template <class Sim>
double level_foothold_x(const Sim& h, double cy, double sy, double x, double y, double lo, double hi, double tolerance,
                        double& pitch) {
  double best = x, best_spread = 1e300;
  const int n = static_cast<int>(std::ceil(std::max(x - lo, hi - x) / kSearchSpacing));
  for (int i = 0; i <= 2 * n; ++i) {
    const int j = (i + 1) / 2 * (i % 2 == 1 ? 1 : -1);  // 0, +1, -1, +2, ...
    const double xc = x + j * kSearchSpacing;
    if (xc < lo || xc > hi) continue;
    double p = 0;
    const double spread = sole_ground_spread(h, cy, sy, xc, y, p);
    if (spread <= tolerance) {
      best = xc;
      break;
    }
    if (spread < best_spread) {
      best_spread = spread;
      best = xc;
    }
  }
  (void)sole_ground_spread(h, cy, sy, best, y, pitch);
  return best;
}

// The highest pelvis (heading frame, at x, y) from which leg k (0 left) reaches its foot frame
// at f with its hip-to-ankle distance at most `reach`.
inline double pelvis_reach_height(const LegGeometry& g, double reach, const Eigen::Vector3d& f, int k, double x, double y) {
  const double side = k == 0 ? 1.0 : -1.0;
  const double dx = f.x() - x, dy = f.y() - (y + side * g.hip_offset_y);
  return f.z() + g.ankle_length + g.hip_drop + g.hip_chain_drop + std::sqrt(std::max(0.0, reach * reach - dx * dx - dy * dy));
}

// A grounded leg k's joint targets from the pelvis `pelvis` (upright along the heading) to
// its foot where it is pinned, at its pin's height (a foot the legs' disagreement lifts a
// little is pulled back down, not followed up) and as it rests (tilted by the ground under
// it, so that the pelvis stays upright); an unpinned foot where it is, at height `hold_z`.
template <class Sim>
void solve_grounded_leg(const Sim& h, const LegGeometry& g, int k, double cy, double sy, double yaw,
                        const Eigen::Vector3d& pelvis, double hold_z, double* qk) {
  Eigen::Vector3d pin_p;
  Eigen::Matrix3d pin_R;
  const bool pinned = h.foot_pin(k, pin_p, pin_R);
  const Eigen::Vector3d w = pinned ? pin_p : h.foot(k).position;
  Eigen::Vector3d f(cy * w.x() + sy * w.y(), -sy * w.x() + cy * w.y(), w.z());
  if (!pinned) f.z() = hold_z;
  const Eigen::Matrix3d Rf = rot_z(-yaw) * (pinned ? pin_R : rotation_wxyz(h.foot(k).quat_wxyz));
  leg_inverse_kinematics(g, k == 0 ? 1 : -1, f - pelvis, std::atan2(-Rf(2, 0), Rf(0, 0)), std::atan2(Rf(2, 1), Rf(2, 2)), qk);
}

// A swing leg k's joint targets that put its foot frame at `f`, pitched by `pitch`, from the
// pelvis as it is (`pelvis_p`, `pelvis_R`): so that it lands where it was planned even when
// the body leans. Out of the leg's reach the foot goes up rather than along the line to the
// hip (a foot left low behind a rising pelvis would be dragged forward, into a riser); a foot
// behind the body that the ankle cannot keep level lifts its heel (toe-off), raised so that
// the toe (`sole_front` ahead of the foot frame) stays where it was.
inline void solve_swing_leg(const RobotDescription& robot, const LegGeometry& g, int k, const Eigen::Vector3d& pelvis_p,
                            const Eigen::Matrix3d& pelvis_R, const Eigen::Vector3d& f, double pitch, double* qk,
                            double sole_front = 0.12) {
  const int side = k == 0 ? 1 : -1;
  auto solve = [&](double foot_pitch, double lift) {
    Eigen::Vector3d rel = pelvis_R.transpose() * (f + Eigen::Vector3d(0, 0, lift) - pelvis_p);
    const double reach = 0.995 * (g.hip_chain_drop + g.thigh_length + g.shank_length);
    const Eigen::Vector3d hip(0, side * g.hip_offset_y, -g.hip_drop);
    const Eigen::Vector3d d = rel + Eigen::Vector3d(0, 0, g.ankle_length) - hip;
    const double h2 = d.x() * d.x() + d.y() * d.y();
    if (d.squaredNorm() > reach * reach && h2 < reach * reach) rel.z() += -std::sqrt(reach * reach - h2) - d.z();
    const Eigen::Matrix3d Rf = pelvis_R.transpose() * rot_y(foot_pitch);
    leg_inverse_kinematics(g, side, rel, std::atan2(-Rf(2, 0), Rf(0, 0)), std::atan2(Rf(2, 1), Rf(2, 2)), qk);
  };
  solve(pitch, 0.0);
  const JointSpec& ankle = robot.joints[static_cast<std::size_t>(6 * k + 4)];
  const double short_by = ankle.lower + 0.05 - qk[4];
  if (short_by > 0) solve(pitch + short_by, sole_front * std::sin(short_by) + 0.03 * (1 - std::cos(short_by)));
}

// The joint-space model a tracking command used: each leg's inertia H, the legs' static load
// (at their weight shares) and the targets' accelerations.
struct TrackingModel {
  std::array<Eigen::Matrix<double, 6, 6>, 2> H{};
  std::array<double, 12> load{}, qdd{};
};

// Tracks joint targets q (at t - dt, t, t + dt; rates and accelerations by central
// differences) by computed torque: each joint's error decays as a critically damped
// second-order system of bandwidth w, with the simulator's own joint-space model (H q'' +
// load, the legs' weight shares `shares` where it takes them) as feed-forward, sent as torque
// with the PD gains off. `model`, when given, receives the model and the targets'
// accelerations the command used.
template <class Sim>
void track_leg_targets(const Sim& h, const std::array<std::array<double, 12>, 3>& q, double dt, double w,
                       const std::array<double, 2>& shares, JointCommand& cmd, TrackingModel* model = nullptr) {
  const RobotDescription& r = h.robot();
  TrackingModel local;
  TrackingModel& m = model != nullptr ? *model : local;
  std::array<Eigen::Matrix<double, 6, 6>, 2>& H = m.H;
  std::array<double, 12>& load = m.load;
  if constexpr (has_support_model<Sim>::value) {
    h.joint_space_model(H, load, shares);
  } else {
    (void)shares;
    h.joint_space_model(H, load);
  }
  Eigen::Matrix<double, 12, 1> qm, qdm;  // (no allocation per physics step)
  h.joint_positions(qm);
  h.joint_velocities(qdm);
  for (int k = 0; k < 2; ++k) {
    Eigen::Matrix<double, 6, 1> acc;
    for (int i = 0; i < 6; ++i) {
      const std::size_t j = static_cast<std::size_t>(6 * k + i);
      const JointSpec& js = r.joints[j];
      const double qt = std::clamp(q[1][j], js.lower, js.upper);
      const double qdt = std::clamp((q[2][j] - q[0][j]) / (2 * dt), -js.velocity_limit, js.velocity_limit);
      const double qddt = std::clamp((q[2][j] - 2 * q[1][j] + q[0][j]) / (dt * dt), -400.0, 400.0);
      m.qdd[j] = qddt;
      acc(i) = qddt + 2 * w * (qdt - qdm(static_cast<Index>(j))) + w * w * (qt - qm(static_cast<Index>(j)));
      cmd.q(static_cast<Index>(j)) = qt;
      cmd.qd(static_cast<Index>(j)) = qdt;
    }
    const Eigen::Matrix<double, 6, 1> tau = H[static_cast<std::size_t>(k)] * acc;
    for (int i = 0; i < 6; ++i) {
      const std::size_t j = static_cast<std::size_t>(6 * k + i);
      const Index jj = static_cast<Index>(j);
      cmd.kp(jj) = 0;
      cmd.kd(jj) = 0;
      cmd.tau_ff(jj) = std::clamp(tau(i) + load[j], -r.joints[j].effort_limit, r.joints[j].effort_limit);
    }
  }
}
}  // namespace detail

/// The scripted gait (see the file comment). Call reset() after the harness is reset, then
/// command() before every physics step; it walks along the heading the robot had at reset.
/// The configuration is taken as given (validate() it first).
class ScriptedGait {
 public:
  explicit ScriptedGait(ScriptedGaitConfig c = {}) : c_(c) {}
  const ScriptedGaitConfig& config() const noexcept { return c_; }

  template <class Sim>
  void reset(const Sim& h) {
    static_assert(is_gait_model_v<Sim>, "ScriptedGait: the simulator must be a gait model (see is_gait_model_v)");
    geometry_ = h.leg_geometry();
    const BasePose bp = h.base_pose();
    const double yaw = yaw_wxyz(bp.quat_wxyz);
    cy_ = std::cos(yaw);
    sy_ = std::sin(yaw);
    yaw_ = yaw;
    const Eigen::Vector3d b = to_heading(bp.position);
    for (int k = 0; k < 2; ++k) {
      const Eigen::Vector3d f = to_heading(h.foot(k).position);
      hold_[static_cast<std::size_t>(k)] = Foothold{f, ground_level(h, f.x(), f.y())};
    }
    line_y_ = 0.5 * (hold_[0].p.y() + hold_[1].p.y());
    x_ = b.x();
    v_ = 0;
    y_ = b.y();
    t_ = 0;
    elapsed_ = 0;
    steps_ = 0;
    unlifted_ = 0;
    lifted_ = false;
    stance_ = 0;  // the first single support is on the left foot
    phase_ = Phase::Double;
    drift_.setZero();
    drift_at_ = 0;
    z_start_ = b.z() - pelvis_level(x_);
    begin_double_support_plan(h);
    dz_ = 0;
    T_ = std::max(T_, kSettle);  // the first double support lowers the pelvis
  }

  /// The command for the next physics step (adapter order = the harness's).
  template <class Sim>
  void command(const Sim& h, JointCommand& cmd) {
    if (cmd.size() != 12) cmd = JointCommand::zeros(12);
    const double dt = h.physics_dt();
    elapsed_ += dt;
    if (phase_ == Phase::Single) {
      const bool grounded = h.foot(1 - stance_).contact;
      lifted_ = lifted_ || !grounded;
      // lift_wait: the clock holds while the swing foot has not yet left the ground
      if (!(c_.lift_wait > 0 && !lifted_ && t_ + dt > c_.lift_wait * T_)) t_ += dt;
    } else {
      t_ += dt;
    }
    if (phase_ == Phase::Double) {
      if (t_ >= T_) begin_single_support(h);
    } else if (h.foot(1 - stance_).contact && t_ > 0.5 * T_) {
      if (!lifted_) ++unlifted_;
      const double z_before = pelvis_at(t_, elapsed_).z();  // the single support's plan
      const int o = 1 - stance_;
      const Eigen::Vector3d f = to_heading(h.foot(o).position);
      hold_[static_cast<std::size_t>(o)] = Foothold{f, ground_level(h, f.x(), f.y())};
      stance_ = o;
      ++steps_;
      begin_double_support_plan(h);
      dz_ = 0;  // the new phase's own height first, then the blend from the old one
      dz_ = z_before - pelvis_at(0.0, elapsed_).z();
    }
    // the pelvis as it is (heading frame), for the swing leg
    const BasePose bp = h.base_pose();
    actual_p_ = to_heading(bp.position);
    actual_R_ = detail::rot_z(-yaw_) * rotation_wxyz(bp.quat_wxyz);
    // targets at t - dt, t, t + dt of the plan: their rates by central differences
    std::array<std::array<double, 12>, 3> q{};
    for (int i = 0; i < 3; ++i) targets_at(h, t_ + (i - 1) * dt, elapsed_ + (i - 1) * dt, q[static_cast<std::size_t>(i)]);
    track(h, q, dt, cmd);
  }

  /// Takes the plan up from the state as it is without starting again: the stepping phase,
  /// its clock, the steps taken and the swing's foothold stay; the feet on the ground become
  /// their footholds; along the heading the pelvis's plan starts from where the pelvis is (in
  /// double support the phase is planned again from there, at the plan's speed, so that the
  /// single support still begins over the stance foot; in single support the plan is moved
  /// along); across the heading and in height the plan is moved to the pelvis and blended
  /// back over kRecover. A swing foot the robot has put down lands as in command(), once past
  /// half its swing. reset() instead starts from the beginning: a double support that settles
  /// the pelvis (kSettle) before the first step. Call it between command()s.
  template <class Sim>
  void replan(const Sim& h) {
    const Eigen::Vector3d b = to_heading(h.base_pose().position);
    for (int k = 0; k < 2; ++k) {
      const bool swinging = phase_ == Phase::Single && k == 1 - stance_;
      if (swinging || !h.foot(k).contact) continue;
      const Eigen::Vector3d f = to_heading(h.foot(k).position);
      hold_[static_cast<std::size_t>(k)] = Foothold{f, ground_level(h, f.x(), f.y())};
    }
    const Eigen::Vector3d before = pelvis_at(t_, elapsed_);  // (with what is left of an earlier shift)
    if (phase_ == Phase::Double) {
      double x = 0, v = 0;
      hermite(std::clamp(t_ / T_, 0.0, 1.0), T_, x0_, v0_, x1_, v1_, x, v);
      x_ = b.x();
      v_ = std::clamp(t_ > T_ ? v1_ : v, 0.0, c_.speed);
      y_ = before.y() - drift_now(elapsed_).y();  // the phase's own lateral plan
      begin_double_support_plan(h);               // (t_ = 0)
      dz_ = 0;                                    // (the shift below carries the height)
    } else {
      const double dx = b.x() - before.x();
      x1_ += dx;
    }
    const Eigen::Vector3d moved = pelvis_at(t_, elapsed_);
    drift_ = drift_now(elapsed_) + Eigen::Vector3d(0, b.y() - moved.y(), b.z() - moved.z());
    drift_at_ = elapsed_;
  }

  /// The planned pelvis now (world frame).
  Eigen::Vector3d planned_pelvis() const { return from_heading(pelvis_at(t_, elapsed_)); }
  /// The swing foot's next foothold (foot frame origin, world frame): where it was last planned.
  Eigen::Vector3d foothold() const { return from_heading(target_.p); }
  /// Steps taken (landings) since reset.
  Index steps() const noexcept { return steps_; }
  /// Of those, the landings of a swing foot that had not left the ground since its single
  /// support began (the robot did not step; see `lift_wait`).
  Index unlifted_landings() const noexcept { return unlifted_; }
  /// The heading it walks along (world yaw, rad): the robot's at reset.
  double heading() const noexcept { return yaw_; }
  /// The joint-space model the last command tracked its targets with (the legs' inertias, their
  /// static load at their support shares, the targets' accelerations; the harness's joint order).
  const detail::TrackingModel& tracking_model() const noexcept { return model_; }

 private:
  enum class Phase { Double, Single };
  struct Foothold {
    Eigen::Vector3d p = Eigen::Vector3d::Zero();  ///< foot frame origin (heading frame)
    double level = 0;                              ///< the level it stands on (sole height)
    double pitch = 0;                              ///< the ground's pitch under it (aware)
  };

  Eigen::Vector3d to_heading(const Eigen::Vector3d& w) const {
    return Eigen::Vector3d(cy_ * w.x() + sy_ * w.y(), -sy_ * w.x() + cy_ * w.y(), w.z());
  }
  Eigen::Vector3d from_heading(const Eigen::Vector3d& p) const {
    return Eigen::Vector3d(cy_ * p.x() - sy_ * p.y(), sy_ * p.x() + cy_ * p.y(), p.z());
  }
  // the planned pelvis (heading frame) at phase time t (elapsed time e since reset)
  Eigen::Vector3d pelvis_at(double t, double e) const {
    double x = 0, v = 0, y = 0;
    if (phase_ == Phase::Double) {
      const double u = std::clamp(t / T_, 0.0, 1.0);
      hermite(u, T_, x0_, v0_, x1_, v1_, x, v);
      if (t > T_) x += v1_ * (t - T_);
      y = y0_ + smoother(u) * (y1_ - y0_);
    } else {
      x = x1_ + v1_ * t;
      y = y1_;
    }
    const Eigen::Vector3d drift = drift_now(e);  // replan(): the pelvis's place, blended back
    y += drift.y();
    const double zu = std::clamp(e / kSettle, 0.0, 1.0);
    double z = pelvis_level(x) + z_start_ + smoother(zu) * (c_.base_height - z_start_);
    // within reach of the feet on the ground (and, towards the landing, of the next foothold)
    for (int k = 0; k < 2; ++k) {
      const bool swinging = phase_ == Phase::Single && k == 1 - stance_;
      if (!swinging) z = std::min(z, reach_height(hold_[static_cast<std::size_t>(k)].p, k, x, y));
    }
    if (phase_ == Phase::Single) {
      const double ramp = smoother(std::clamp((t / T_ - 0.3) / 0.5, 0.0, 1.0));
      z = std::min(z, reach_height(target_.p, 1 - stance_, x, y) + (1 - ramp) * 0.3);
    }
    // a new phase changes what bounds the height: from the last phase's height, smoothly
    z += dz_ * (1 - smoother(std::clamp(t / kHeightBlend, 0.0, 1.0)));
    return Eigen::Vector3d(x, y, z + drift.z());
  }
  // what is left at elapsed time e of the last replan()'s shift
  Eigen::Vector3d drift_now(double e) const {
    return drift_ * (1 - smoother(std::clamp((e - drift_at_) / kRecover, 0.0, 1.0)));
  }

  // the highest pelvis (at x, y) from which leg k reaches its foot frame at f
  double reach_height(const Eigen::Vector3d& f, int k, double x, double y) const {
    return detail::pelvis_reach_height(geometry_, c_.leg_reach, f, k, x, y);
  }

  // the joint targets at phase time t: both legs from the planned pelvis (upright, along the
  // heading), so that the targets and their rates are smooth; the PD absorbs the rest
  template <class Sim>
  void targets_at(const Sim& h, double t, double e, std::array<double, 12>& q) const {
    const Eigen::Vector3d pelvis = pelvis_at(t, e);
    for (int k = 0; k < 2; ++k) {
      double* qk = &q[static_cast<std::size_t>(6 * k)];
      const bool swinging = phase_ == Phase::Single && k == 1 - stance_;
      if (!swinging) {
        detail::solve_grounded_leg(h, geometry_, k, cy_, sy_, yaw_, pelvis, hold_[static_cast<std::size_t>(k)].p.z(), qk);
        continue;
      }
      // the swing foot to its target in the world, from the pelvis as it is (so that it lands
      // where it was planned even when the body leans), level
      detail::solve_swing_leg(h.robot(), geometry_, k, actual_p_, actual_R_, swing_at(t), target_.pitch, qk);
    }
  }

  // the share of the weight each leg carries as planned: the stance leg all of it in single
  // support; in double support the pelvis's place between the feet (laterally)
  std::array<double, 2> support_shares() const {
    if (phase_ == Phase::Single) return stance_ == 0 ? std::array<double, 2>{{1.0, 0.0}} : std::array<double, 2>{{0.0, 1.0}};
    const double yl = hold_[0].p.y(), yr = hold_[1].p.y();
    const double y = pelvis_at(t_, elapsed_).y();
    const double s = std::abs(yl - yr) > 1e-3 ? std::clamp((y - yr) / (yl - yr), 0.0, 1.0) : 0.5;
    return {{s, 1.0 - s}};
  }

  double sole_front() const { return detail::kSoleFront; }
  double sole_back() const { return detail::kSoleBack; }
  double sole_centre() const { return 0.5 * (sole_front() + sole_back()); }
  // the level the pelvis height follows: the levels the feet stand on, linear in between
  // (in single support the stance foot's and, as planned, the next foothold's)
  double pelvis_level(double x) const {
    const Foothold& st = hold_[static_cast<std::size_t>(stance_)];
    const Foothold& other = phase_ == Phase::Single ? target_ : hold_[static_cast<std::size_t>(1 - stance_)];
    double xa = st.p.x() + sole_centre(), xb = other.p.x() + sole_centre();
    double la = st.level, lb = other.level;
    if (xb < xa) {
      std::swap(xa, xb);
      std::swap(la, lb);
    }
    if (xb - xa < 0.05) return std::max(la, lb);
    const double f = std::clamp((x - xa) / (xb - xa), 0.0, 1.0);
    return la + f * (lb - la);
  }

  // 0 -> 1 with zero rate and acceleration at both ends
  static double smoother(double u) { return u * u * u * (10 + u * (-15 + 6 * u)); }
  // the quintic from (x0, v0) to (x1, v1) over T with zero acceleration at both ends, at u = t / T
  static void hermite(double u, double T, double x0, double v0, double x1, double v1, double& x, double& v) {
    const double u2 = u * u, u3 = u2 * u, u4 = u3 * u, u5 = u4 * u;
    x = (1 - 10 * u3 + 15 * u4 - 6 * u5) * x0 + (u - 6 * u3 + 8 * u4 - 3 * u5) * T * v0 +
        (10 * u3 - 15 * u4 + 6 * u5) * x1 + (-4 * u3 + 7 * u4 - 3 * u5) * T * v1;
    v = ((-30 * u2 + 60 * u3 - 30 * u4) * (x0 - x1)) / T + (1 - 18 * u2 + 32 * u3 - 15 * u4) * v0 +
        (-12 * u2 + 28 * u3 - 15 * u4) * v1;
  }

  // plan the double support that leads into single support on stance_, and the step after it
  // (the caller blends the height: dz_)
  template <class Sim>
  void begin_double_support_plan(const Sim& h) {
    if (phase_ == Phase::Single) {  // from where the single support's plan is now
      x_ = x1_ + v1_ * t_;
      v_ = v1_;
      y_ = y1_;
    }
    phase_ = Phase::Double;
    t_ = 0;
    const int s = stance_, o = 1 - s;
    const Foothold& st = hold_[static_cast<std::size_t>(s)];
    plan_foothold(h, st, o);
    // the single support that follows: the pelvis crosses [back, front] of the stance foot
    const double v_goal = std::min(c_.speed, v_ + c_.speed_step);
    const double x_end = st.p.x() + c_.window_front;
    const Eigen::Vector3d from = hold_[static_cast<std::size_t>(o)].p;
    // the swing's length: over, and up and down by what it must clear
    const double top = path_top(h, from, target_.p);
    const double over = (target_.p - from).head<2>().norm();
    const double up = top - hold_[static_cast<std::size_t>(o)].level, down = top - target_.level;
    // aware: the rise and the descent at their own speed (a rear leg lifting its foot up a
    // stair is nearly straight: a fast rise asks its knee for more than it can track)
    const double ts = c_.terrain_aware
                          ? std::max(c_.min_swing_time, over / c_.swing_speed + (up + down + 2 * c_.clearance) / c_.lift_speed)
                          : std::max(c_.min_swing_time, (over + up + down) / c_.swing_speed);
    double x_start = std::max(st.p.x() + c_.window_back, x_);
    double v1 = std::max(0.05, v_goal);
    for (int it = 0; it < 2; ++it) {
      const double Tss = std::max(ts, (x_end - x_start) / std::max(0.05, v_goal));
      v1 = std::max(0.0, x_end - x_start) / Tss;
      x_start = std::max(st.p.x() + c_.window_back, x_ + 0.5 * (v_ + v1) * c_.min_double_support);
      x_start = std::min(x_start, x_end - 0.02);
    }
    Tss_ = std::max(ts, std::max(0.0, x_end - x_start) / std::max(0.05, v1));
    v1 = std::max(0.0, x_end - x_start) / Tss_;
    x0_ = x_;
    v0_ = v_;
    x1_ = std::max(x_start, x_);
    v1_ = v1;
    const double d = x1_ - x0_;
    T_ = std::max(c_.min_double_support, (v0_ + v1_) > 1e-6 ? 2 * d / (v0_ + v1_) : 0.3);
    // aware: at least at the gait's speed on average (the harness's double support is
    // quasi-static; a long step after a slow single support would otherwise take as long)
    if (c_.terrain_aware && d > 0) T_ = std::max(c_.min_double_support, std::min(T_, d / c_.speed));
    if (d < 1e-6 && v0_ + v1_ < 1e-6) T_ = 0.3;
    y0_ = y_;
    const double side = s == 0 ? 1.0 : -1.0;
    y1_ = st.p.y() - side * c_.inset;
  }

  template <class Sim>
  void begin_single_support(const Sim& h) {
    const double z_before = pelvis_at(t_, elapsed_).z();
    begin_single_support_plan(h);
    dz_ = 0;  // the new phase's own height first, then the blend from the old one
    dz_ = z_before - pelvis_at(0.0, elapsed_).z();
  }
  template <class Sim>
  void begin_single_support_plan(const Sim& h) {
    phase_ = Phase::Single;
    t_ = 0;
    T_ = Tss_;
    lifted_ = false;
    const int o = 1 - stance_;
    lift_ = to_heading(h.foot(o).position);
    // clearance: over the levels the foot left and aims for
    clear_z_ = path_top(h, lift_, target_.p) + h.leg_geometry().sole_depth() + c_.clearance;
    // aware: the swing's rise, move over and descent take shares of its time in proportion to
    // the time each needs at its speed (see swing_at)
    const double rise = std::max(0.0, clear_z_ - lift_.z()) / c_.lift_speed;
    const double over = (target_.p - lift_).head<2>().norm() / c_.swing_speed;
    const double fall = std::max(0.0, clear_z_ - target_.p.z() - kApproach) / c_.lift_speed;
    const double total = std::max(1e-9, rise + over + fall);
    share_rise_ = rise / total;
    share_over_ = over / total;
  }

  // the level the swing from a to b must clear: the higher of the two footholds' (and,
  // terrain-aware, the highest ground the sole passes over on the way)
  template <class Sim>
  double path_top(const Sim& h, const Eigen::Vector3d& a, const Eigen::Vector3d& b) const {
    const int o = 1 - stance_;
    double top = std::max(hold_[static_cast<std::size_t>(o)].level, target_.level);
    if (c_.terrain_aware) top = std::max(top, detail::sole_path_top(h, cy_, sy_, a, b));
    return top;
  }

  // the next foothold for foot o after stance st: a nominal step (shorter while the gait
  // speeds up) wherever it falls, at the level of the ground under the sole there (the gait
  // knows where it puts its foot down, not what lies between)
  template <class Sim>
  void plan_foothold(const Sim& h, const Foothold& st, int o) {
    const double side = o == 0 ? 1.0 : -1.0;
    double L = c_.step_length * std::clamp(0.4 + v_ / c_.speed, 0.4, 1.0);
    if (steps_ == 0) L *= 0.5;
    double x = st.p.x() + L;
    const double y = line_y_ + side * 0.5 * c_.step_width;
    target_.pitch = 0;
    if (c_.terrain_aware) {
      // the nearest foothold to the nominal one (within the step range) whose sole rests on
      // level ground, or failing that the most level one
      x = detail::level_foothold_x(h, cy_, sy_, x, y, st.p.x() + c_.min_step, st.p.x() + c_.max_step, c_.level_tolerance,
                                   target_.pitch);
    }
    target_.level = ground_level(h, x, y);
    target_.p = Eigen::Vector3d(x, y, target_.level + geometry_.sole_depth());
  }
  // the highest ground under a level sole whose foot frame is at heading-frame (x, y)
  // (n > 2: on an n x n grid over the sole, not only its corners)
  template <class Sim>
  double ground_level(const Sim& h, double x, double y, int n = 2) const {
    return detail::sole_ground_level(h, cy_, sy_, x, y, n);
  }

  // where the swing foot frame should be now (heading frame)
  Eigen::Vector3d swing_at(double t) const {
    const double u = std::max(0.0, t / T_);
    Eigen::Vector3d p = lift_;
    if (c_.terrain_aware) {
      // up, over, down in the shares of 90 % of the swing their lengths need, each starting
      // as the one before is three quarters done (up before over: the toe clears a riser or a
      // hurdle's face), then the same slow approach
      const double b1 = 0.9 * share_rise_, b2 = 0.9 * (share_rise_ + share_over_);
      const double r1 = b1 + 0.25 * (b2 - b1), h0 = 0.75 * b1, h1 = b2 + 0.25 * (0.9 - b2);
      const double sm = h1 > h0 ? smoother(std::clamp((u - h0) / (h1 - h0), 0.0, 1.0)) : (u >= h0 ? 1.0 : 0.0);
      p.head<2>() = lift_.head<2>() + sm * (target_.p.head<2>() - lift_.head<2>());
      if (u < 0.9) {
        const double zu = r1 > 0 ? smoother(std::clamp(u / r1, 0.0, 1.0)) : 1.0;
        const double zd = 0.9 > b2 ? smoother(std::clamp((u - b2) / (0.9 - b2), 0.0, 1.0)) : 1.0;
        p.z() = lift_.z() + (clear_z_ - lift_.z()) * zu + (target_.p.z() + kApproach - clear_z_) * zd;
      } else {
        p.z() = target_.p.z() + kApproach - kApproachSpeed * (u - 0.9) * T_;
      }
      return p;
    }
    const double sm = smoother(std::clamp((u - 0.15) / 0.65, 0.0, 1.0));
    p.head<2>() = lift_.head<2>() + sm * (target_.p.head<2>() - lift_.head<2>());
    // down onto the foothold with no speed left (a fast touchdown would carry the leg's
    // momentum into the support), then slowly on until the ground is found
    if (u < 0.3) {
      p.z() = lift_.z() + (clear_z_ - lift_.z()) * smoother(u / 0.3);
    } else if (u < 0.7) {
      p.z() = clear_z_;
    } else if (u < 0.9) {
      p.z() = clear_z_ + (target_.p.z() + kApproach - clear_z_) * smoother((u - 0.7) / 0.2);
    } else {
      p.z() = target_.p.z() + kApproach - kApproachSpeed * (u - 0.9) * T_;
    }
    return p;
  }

  // PD on the targets with the harness's model as feed-forward (see the file comment)
  template <class Sim>
  void track(const Sim& h, const std::array<std::array<double, 12>, 3>& q, double dt, JointCommand& cmd) {
    detail::track_leg_targets(h, q, dt, c_.tracking_bandwidth, support_shares(), cmd, &model_);
  }

  static constexpr double kSettle = 0.6;         ///< s to lower the pelvis at the start
  static constexpr double kHeightBlend = 0.15;   ///< s to blend the height into a new phase
  static constexpr double kRecover = 0.3;        ///< s to blend a replan()'s shift back into the plan
  static constexpr double kApproach = 0.02;      ///< the sole slows down this far above its foothold (m)
  static constexpr double kApproachSpeed = 0.2;  ///< and comes down at this (m/s)

  ScriptedGaitConfig c_;
  LegGeometry geometry_;
  double cy_ = 1, sy_ = 0, yaw_ = 0;  ///< the heading frame (the robot's yaw at reset)
  double line_y_ = 0;                 ///< the walking line (heading frame)
  Eigen::Vector3d actual_p_ = Eigen::Vector3d::Zero();     ///< the pelvis as it is (heading frame)
  Eigen::Matrix3d actual_R_ = Eigen::Matrix3d::Identity();
  Phase phase_ = Phase::Double;
  int stance_ = 0;
  Index steps_ = 0, unlifted_ = 0;
  bool lifted_ = false;             ///< the swing foot has left the ground in this single support
  std::array<Foothold, 2> hold_{};  ///< where the feet stand (the swing foot: where it left)
  Foothold target_;                 ///< the swing foot's next foothold
  Eigen::Vector3d lift_ = Eigen::Vector3d::Zero();  ///< the swing foot where it lifted
  double clear_z_ = 0;                              ///< its height over the swing
  double share_rise_ = 0.3, share_over_ = 0.4;       ///< aware: the swing's shares (swing_at)
  double t_ = 0, T_ = 0.3, Tss_ = 0.3;  ///< phase time, phase length, next single support's
  double elapsed_ = 0;                  ///< since reset
  double x_ = 0, v_ = 0, y_ = 0;        ///< the plan where a phase began
  double x0_ = 0, v0_ = 0, x1_ = 0, v1_ = 0, y0_ = 0, y1_ = 0;  ///< the phase's ends
  double z_start_ = 0, dz_ = 0;  ///< the pelvis height at reset; the height blended into a phase
  Eigen::Vector3d drift_ = Eigen::Vector3d::Zero();  ///< replan(): the lateral and height shift (heading frame)
  double drift_at_ = 0;                              ///< and when it was made (elapsed time)
  detail::TrackingModel model_;                      ///< the model the last command used
};

}  // namespace cmoe
