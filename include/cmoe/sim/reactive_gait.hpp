// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// A walking controller without a clock or a plan: ReactiveGait's command at a physics step is
/// a function of the simulator's state as it is (the pelvis where the grounded legs put it, the
/// feet and their contacts, the ground under the next foothold) and of the heading it walks
/// along. It walks the way the scripted gait does (sim/scripted_gait.hpp: the same legs'
/// inverse kinematics, the same computed-torque tracking, the same windows over the stance
/// foot), but what the scripted gait keeps as a plan it reads from the state each step:
///   - the support: one foot on the ground is the stance foot, the other swings; with both on
///     the ground the pelvis moves onto the front foot, and the rear foot lifts once the pelvis
///     is over the front foot's window (`window_back`) and `inset` inside it sideways;
///   - the pelvis: where the stance leg's joints put it over its pinned foot (the pose without
///     the tipping about the support, whose tilt would otherwise feed back into the legs);
///   - the phase: in single support u = (pelvis x - stance foot x - window_back) / (window_front
///     - window_back), the pelvis's progress across the stance foot's window;
///   - the pelvis's motion: on at `speed`, so that single support has no acceleration and the
///     zero-moment point stays under the pelvis (a velocity read back from the joints would
///     carry their noise, and following it would lock in every disturbance); in double support,
///     quasi-static in the harness, it slows only where it waits for its sideways shift, and
///     where it has gone beyond the wait's end it is pulled back there; once the rear foot is
///     to lift, it likewise stops halfway across the stance foot's window until that foot is
///     off the ground, and a swing foot that lags well behind where a lift on time would have
///     brought it slows the pelvis (so that after a late lift it starts from rest as the foot
///     comes over, not at `speed` at once); sideways and in height it is pulled towards the
///     stance foot's inset and `base_height` above the feet's levels;
///   - the swing: the foothold is `step_length` ahead of the stance foot and `step_width` beside
///     it; the foot rises from a lift the harness takes as a lift-off at once (kLiftStart) to
///     `clearance` over the levels it leaves and aims for, moves over, once off the ground, at
///     the velocity that brings it to the foothold when u reaches kLandPhase, and comes down.
/// A robot that stands, lags, steps short or puts the swing foot down early is answered from
/// where it is: there is no plan to leave and nothing to take up again (replan() does
/// nothing), so the command, and the imitation labels made from it (sim/gait_expert.hpp),
/// depend only on the state: the feet relative to the pelvis (the joints), the contacts, the
/// ground ahead (the height map), not on a clock or a history.
///
/// With `reactive_aware` (off by default) it also reads the ground, for stairs, still from the
/// state alone:
///   - the foothold is the nearest to the nominal step whose sole rests on level ground
///     (`min_step`-`max_step` from the stance foot, `level_tolerance`: the scripted gait's
///     search; with `step_extension`, where none in that range is level, the nearest level one
///     up to that much further on), moved on by kEdgeClear where an edge lies just behind the
///     sole;
///   - the swing rises over the highest ground between the foot and its foothold, moves over
///     only once half the clearance above the ground just ahead (kAhead), and stays above that
///     ground until it is over the foothold; on a step to another level (more than kRiser) the
///     whole swing is timed (the pelvis slows where the foot lags the foothold's step, not only
///     the lift's);
///   - stepping up (the front foot on a tread more than kRiser above the rear one): in double
///     support the pelvis stays at the rear foot's level, kStepUpDrop below `base_height`, and
///     the rear foot lifts where its leg would no longer carry the pelvis on (kStretch); in
///     single support on the higher foot the pelvis goes on at kUpSpeed at least until
///     u = kUpPhase whatever the swing (a swing leg below and behind drags the mass back), and
///     the stance leg raises it.
///
/// Stated limits: without `reactive_aware`, the flat-ground gait only (nominal footholds: no
/// search for level ground, no clearance over the ground between footholds but the ground
/// under the swing foot with `swing_floor`, no landing in a slope's plane), so rough ground and
/// slopes; with it, stairs up at about 0.3 m/s (docs/results.md); no stairs down, gaps or
/// hurdles either way (no step down taken low, no jump, no high step over an obstacle); no
/// turning; the lateral footholds follow the stance foot (no walking line).

#include "cmoe/core/types.hpp"
#include "cmoe/robot/robot_state.hpp"
#include "cmoe/sim/adapter.hpp"
#include "cmoe/sim/leg_kinematics.hpp"
#include "cmoe/sim/scripted_gait.hpp"

CMOE_EIGEN_INCLUDE_BEGIN  // GCC bug 105593, see core/types.hpp
#include <Eigen/Core>
#include <Eigen/Geometry>
CMOE_EIGEN_INCLUDE_END

#include <algorithm>  // clamp, max, min
#include <array>      // array
#include <cmath>      // abs, cos, floor, isfinite, sin, sqrt
#include <string>     // string

namespace cmoe {

/// The reactive gait (see the file comment). It reads the same configuration as the scripted
/// gait and uses speed, step_length, step_width, base_height, leg_reach, clearance,
/// window_back, window_front, inset, swing_speed, tracking_bandwidth and swing_floor, and with
/// reactive_aware also min_step, max_step, level_tolerance and step_extension; the rest are the
/// scripted gait's.
/// Call reset() after the simulator is reset (it takes the heading), then command() before
/// every physics step. The configuration is taken as given (validate() it).
class ReactiveGait {
 public:
  explicit ReactiveGait(ScriptedGaitConfig c = {}) : c_(c) {}
  const ScriptedGaitConfig& config() const noexcept { return c_; }

  /// What the last command() read from the state.
  struct Reading {
    bool single = false;  ///< single support (the swing foot may still be on the ground, lifting)
    int stance = 0;       ///< the stance foot (single), or the foot the pelvis moves onto (double)
    double phase = 0;     ///< single: u (see the file comment); double: the shift's progress in [0, 1]
    Eigen::Vector3d foothold = Eigen::Vector3d::Zero();  ///< single: the swing foot's, heading frame
    double speed = 0;     ///< the pelvis's forward velocity as read
    Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  ///< the pelvis's velocity as commanded (heading frame)
  };

  template <class Sim>
  void reset(const Sim& h) {
    static_assert(is_gait_model_v<Sim>, "ReactiveGait: the simulator must be a gait model (see is_gait_model_v)");
    geometry_ = h.leg_geometry();
    yaw_ = yaw_wxyz(h.base_pose().quat_wxyz);
    cy_ = std::cos(yaw_);
    sy_ = std::sin(yaw_);
    plan_ = to_heading(h.base_pose().position);
    reading_ = Reading{};
  }

  /// The command for the next physics step (adapter order = the harness's).
  template <class Sim>
  void command(const Sim& h, JointCommand& cmd) {
    if (cmd.size() != 12) cmd = JointCommand::zeros(12);
    const double dt = h.physics_dt();
    State s = read(h);
    Eigen::Vector3d v;
    decide(h, s, v);
    // targets at -dt, 0, +dt from the state as it is: the pelvis moved on at v, the swing foot
    // along its own velocity (its height along the phase's profile)
    std::array<std::array<double, 12>, 3> q{};
    for (int i = 0; i < 3; ++i) targets(h, s, v, (i - 1) * dt, q[static_cast<std::size_t>(i)]);
    plan_ = s.p + v * dt;
    std::array<double, 2> shares{{0.5, 0.5}};
    if (reading_.single) {
      shares = reading_.stance == 0 ? std::array<double, 2>{{1.0, 0.0}} : std::array<double, 2>{{0.0, 1.0}};
    } else {
      const double yl = s.f[0].y(), yr = s.f[1].y();
      const double w = std::abs(yl - yr) > 1e-3 ? std::clamp((s.p.y() - yr) / (yl - yr), 0.0, 1.0) : 0.5;
      shares = {{w, 1.0 - w}};
    }
    detail::track_leg_targets(h, q, dt, c_.tracking_bandwidth, shares, cmd, &model_);
  }

  /// Nothing to take up: the command is made from the state each step.
  template <class Sim>
  void replan(const Sim&) {}

  /// The pelvis as the last command moves it on (world frame): one physics step ahead.
  Eigen::Vector3d planned_pelvis() const { return from_heading(plan_); }
  /// The swing foot's foothold as the last command read it (world frame).
  Eigen::Vector3d foothold() const { return from_heading(reading_.foothold); }
  const Reading& reading() const noexcept { return reading_; }
  /// The heading it walks along (world yaw, rad): the robot's at reset.
  double heading() const noexcept { return yaw_; }
  /// The joint-space model the last command used (as ScriptedGait::tracking_model()).
  const detail::TrackingModel& tracking_model() const noexcept { return model_; }

 private:
  struct State {
    Eigen::Vector3d p = Eigen::Vector3d::Zero();  ///< pelvis where the grounded legs put it (heading frame)
    Eigen::Vector3d actual = Eigen::Vector3d::Zero();  ///< pelvis as it is (tipped)
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();   ///< its orientation as it is
    double vx = 0;  ///< its forward velocity
    std::array<Eigen::Vector3d, 2> f{};
    std::array<bool, 2> contact{{false, false}};
    std::array<Eigen::Vector3d, 2> leg_pelvis{};  ///< where each grounded leg puts the pelvis
    std::array<double, 2> leg_vx{{0.0, 0.0}};     ///< and its forward velocity
    std::array<bool, 2> pinned{{false, false}};
  };

  Eigen::Vector3d to_heading(const Eigen::Vector3d& w) const {
    return Eigen::Vector3d(cy_ * w.x() + sy_ * w.y(), -sy_ * w.x() + cy_ * w.y(), w.z());
  }
  Eigen::Vector3d from_heading(const Eigen::Vector3d& p) const {
    return Eigen::Vector3d(cy_ * p.x() - sy_ * p.y(), sy_ * p.x() + cy_ * p.y(), p.z());
  }
  static double smoother(double u) { return u * u * u * (10 + u * (-15 + 6 * u)); }

  template <class Sim>
  State read(const Sim& h) const {
    State s;
    const BasePose bp = h.base_pose();
    s.p = s.actual = to_heading(bp.position);
    s.R = detail::rot_z(-yaw_) * rotation_wxyz(bp.quat_wxyz);
    for (int k = 0; k < 2; ++k) {
      const FootContact fc = h.foot(k);
      s.f[static_cast<std::size_t>(k)] = to_heading(fc.position);
      s.contact[static_cast<std::size_t>(k)] = fc.contact;
    }
    // the pelvis where each grounded leg puts it over its pinned foot (the pose its joints
    // give, without the tipping about the support) and its forward velocity as its joints move
    // it (their rates through the leg's Jacobian, the foot held); decide() takes the stance
    // leg's, and the pose and twist as they are where that leg is not pinned
    Eigen::Matrix<double, 12, 1> q, qd;
    h.joint_positions(q);
    h.joint_velocities(qd);
    for (int k = 0; k < 2; ++k) {
      Eigen::Vector3d pin_p;
      Eigen::Matrix3d pin_R;
      if (!s.contact[static_cast<std::size_t>(k)] || !h.foot_pin(k, pin_p, pin_R)) continue;
      LegFrames L;
      leg_forward_kinematics(geometry_, k == 0 ? 1 : -1, q.data() + 6 * k, L);
      const Eigen::Matrix3d Rk = detail::rot_z(-yaw_) * pin_R * L.foot_rotation.transpose();
      const std::size_t kk = static_cast<std::size_t>(k);
      s.leg_pelvis[kk] = to_heading(pin_p) - Rk * L.foot;
      const Eigen::Matrix<double, 6, 6> J = foot_jacobian(L);
      s.leg_vx[kk] = -(Rk * (J.topRows<3>() * qd.segment<6>(6 * k))).x();
      s.pinned[kk] = true;
    }
    s.vx = (s.R * h.base_twist().linear).x();
    if (!std::isfinite(s.vx)) s.vx = 0;
    return s;
  }

  // the highest ground under a level sole whose foot frame is at heading-frame (x, y)
  template <class Sim>
  double ground_level(const Sim& h, double x, double y) const {
    return detail::sole_ground_level(h, cy_, sy_, x, y);
  }
  // true where the ground under a sole at (x, y) is level (within kLevelSole): a tread, not a slope
  template <class Sim>
  bool level_sole(const Sim& h, double x, double y) const {
    double lo = 1e300, hi = -1e300;
    for (double sx : {detail::kSoleBack, detail::kSoleFront})
      for (double sw : {-detail::kSoleHalfWidth, detail::kSoleHalfWidth}) {
        const double z = detail::heading_terrain_height(h, cy_, sy_, x + sx, y + sw);
        lo = std::min(lo, z);
        hi = std::max(hi, z);
      }
    return hi - lo < kLevelSole;
  }
  // a step up: the stance foot, at level `level`, on a tread more than kRiser above `lower`
  template <class Sim>
  bool steps_up(const Sim& h, const Eigen::Vector3d& stance, double level, double lower) const {
    return level > lower + kRiser && level_sole(h, stance.x(), stance.y());
  }
  // the pelvis's place sideways over foot k: `inset` inside it
  double inset_y(const State& s, int k) const { return s.f[static_cast<std::size_t>(k)].y() - (k == 0 ? 1.0 : -1.0) * c_.inset; }
  // the highest pelvis (at x, y) from which leg k reaches its foot frame at f
  double reach_height(const Eigen::Vector3d& f, int k, double x, double y) const {
    return detail::pelvis_reach_height(geometry_, c_.leg_reach, f, k, x, y);
  }

  // the pelvis's forward velocity where it is to stop: `past` beyond the stop it is pulled back
  // there (at its distance over kHoldTime, at most kHoldSpeed); before it, `speed` scaled down
  // to 0 over the last kWait
  double held_speed(double past) const {
    return past > 0 ? -std::min(kHoldSpeed, past / kHoldTime) : c_.speed * std::clamp(-past / kWait, 0.0, 1.0);
  }

  // the support, the phase, the foothold (into reading_) and the pelvis's velocity v
  template <class Sim>
  void decide(const Sim& h, State& s, Eigen::Vector3d& v) {
    Reading r;
    const double window = c_.window_front - c_.window_back;
    // the support: both down, the front foot takes the pelvis (feet side by side: the one the
    // pelvis is nearer sideways, the left when centred); one down, it is the stance foot
    const bool both = s.contact[0] && s.contact[1];
    if (both) {
      const double dx = s.f[0].x() - s.f[1].x();
      r.stance = dx > kTie ? 0 : dx < -kTie ? 1 : -1;
      if (r.stance < 0) r.stance = s.actual.y() >= 0.5 * (s.f[0].y() + s.f[1].y()) - kTieY ? 0 : 1;
    } else {
      r.stance = s.contact[1] && !s.contact[0] ? 1 : 0;
      if (!s.contact[0] && !s.contact[1]) r.stance = s.f[0].z() <= s.f[1].z() ? 0 : 1;  // (the lower foot)
    }
    // the pelvis where that leg puts it (the reference of every plan below)
    if (s.pinned[static_cast<std::size_t>(r.stance)]) {
      s.p = s.leg_pelvis[static_cast<std::size_t>(r.stance)];
      s.vx = s.leg_vx[static_cast<std::size_t>(r.stance)];
    }
    double vx = s.vx, vy = 0, y_goal = s.p.y();
    if (both) {
      const int front = r.stance, rear = 1 - front;
      const double xe = s.f[static_cast<std::size_t>(front)].x() + c_.window_back;
      const double D = std::max(xe - (s.f[static_cast<std::size_t>(rear)].x() + c_.window_front), kMinShift);
      const double lambda = std::clamp((s.p.x() - (xe - D)) / D, 0.0, 1.0);
      const double ya = inset_y(s, rear), yb = inset_y(s, front);
      y_goal = ya + smoother(lambda) * (yb - ya);
      // (reactive_aware: or where the rear leg, a tread below, would not reach the pelvis a little
      // further on: it lifts from where the pelvis can still be carried)
      const bool stretched = c_.reactive_aware &&
                             reach_height(s.f[static_cast<std::size_t>(rear)], rear, s.p.x() + kStretch, s.p.y()) < s.p.z();
      const bool ready = (s.p.x() >= xe - kReadyX || stretched) && std::abs(s.p.y() - yb) <= kShiftTolerance;
      if (ready) {
        r.single = true;
      } else {
        r.phase = lambda;
        // quasi-static: towards the speed, slowing where the pelvis waits for its sideways
        // shift, and back to the wait's end where it has gone beyond it (errors in the joints
        // would otherwise ratchet it forward, past the front foot's toes, while it waits)
        vx = held_speed(s.p.x() - (xe + kWait));
        // the shift's own rate as the pelvis moves on, and the error pulled in
        const double u = lambda, ds = 30 * u * u * (1 - u) * (1 - u);  // d smoother / d lambda
        const double ff = lambda > 0 && lambda < 1 ? ds * (yb - ya) * vx / D : 0.0;
        vy = ff + (y_goal - s.p.y()) / kLateralTime;
      }
    } else {
      r.single = true;
    }
    const std::size_t st = static_cast<std::size_t>(r.stance), sw = 1 - st;
    const double level_st = ground_level(h, s.f[st].x(), s.f[st].y());
    double z_goal = 0;
    if (r.single) {
      r.phase = (s.p.x() - (s.f[st].x() + c_.window_back)) / window;
      // on at the gait's speed: no acceleration in single support, so that the zero-moment
      // point stays under the pelvis (a velocity read from the joints would carry their noise)
      vx = c_.speed;
      // while the swing foot is still on the ground (lifting), the pelvis goes no further than
      // u = kLiftHold and is pulled back there from beyond: a pelvis that ran on over the
      // stance foot's toes would leave the swing no phase to rise in (past kLandPhase its
      // profile comes down), and the walk would stop with both feet down
      if (s.contact[sw]) vx = held_speed(s.p.x() - (s.f[st].x() + c_.window_back + kLiftHold * window));
      y_goal = inset_y(s, r.stance);
      vy = (y_goal - s.p.y()) / kLateralTime;
      // the foothold: a step ahead of the stance foot, beside it (reactive_aware: the nearest
      // to that whose sole rests on level ground, within the step range from the stance foot)
      const double y = s.f[st].y() - (r.stance == 0 ? 1.0 : -1.0) * c_.step_width;
      double x = s.f[st].x() + c_.step_length;
      if (c_.reactive_aware) {
        double pitch = 0;
        const double hi = s.f[st].x() + c_.max_step;
        x = detail::level_foothold_x(h, cy_, sy_, x, y, s.f[st].x() + c_.min_step, hi, c_.level_tolerance, pitch);
        // (none level in range: with step_extension, the nearest level one a little further on)
        if (c_.step_extension > 0 && detail::sole_ground_spread(h, cy_, sy_, x, y, pitch) > c_.level_tolerance) {
          const int n = static_cast<int>(std::floor(c_.step_extension / detail::kSearchSpacing + 1e-9));
          for (int i = 1; i <= n; ++i) {
            const double xc = hi + i * detail::kSearchSpacing;
            if (detail::sole_ground_spread(h, cy_, sy_, xc, y, pitch) <= c_.level_tolerance) {
              x = xc;
              break;
            }
          }
        }
        // (and clear of an edge behind the sole: a foot put down short would land on it)
        const double lvl = ground_level(h, x, y);
        if (detail::heading_terrain_height(h, cy_, sy_, x + detail::kSoleBack - kEdgeClear, y) < lvl - kRiser &&
            level_sole(h, x + kEdgeClear, y))
          x += kEdgeClear;
      }
      r.foothold = Eigen::Vector3d(x, y, ground_level(h, x, y) + geometry_.sole_depth());
      // a swing behind its time holds the pelvis back. A foot that lifted on time (at u = 0, a
      // step behind the stance foot) and came over evenly to reach the foothold at kLandPhase is
      // at `on_time` when the pelvis is at u, up to the lift hold (u = kLiftHold, 0.035 m ahead
      // of the stance foot with the default gait); a swing foot behind that by more than
      // kLagFree slows the pelvis, to rest kLagSpan further. After a late lift (the lift hold's
      // pelvis at rest, the rear foot a step behind) the pelvis thus starts slowly and speeds up
      // as the foot comes over, where `speed` at once would put the zero-moment point behind
      // the stance heel; a foot that lifted on time lags less (at most 0.065 m in the walk on
      // flat ground without noise)
      // (reactive_aware, a step to another level: the step is the foothold's, from as far behind
      // the stance foot as it is ahead, and the whole swing is timed, more tightly: a swing that
      // clears a riser first and moves over after would otherwise be put down short of the
      // foothold, against the riser)
      if (c_.reactive_aware && std::abs(r.foothold.z() - geometry_.sole_depth() - level_st) > kRiser) {
        const double L = r.foothold.x() - s.f[st].x();
        const double on_time = s.f[st].x() - L + 2 * L * std::clamp(r.phase, 0.0, kLandPhase) / kLandPhase;
        vx = std::min(vx, c_.speed * std::clamp(1.0 - (on_time - s.f[sw].x() - kAwareLagFree) / kAwareLagSpan, 0.0, 1.0));
        // (stepping up: the swing leg behind and below drags the mass back; the pelvis goes on
        // to the middle of the window whatever the swing)
        if (!s.contact[sw] && steps_up(h, s.f[st], level_st, ground_level(h, s.f[sw].x(), s.f[sw].y())) && r.phase < kUpPhase)
          vx = std::max(vx, kUpSpeed);
      } else {
        const double on_time = s.f[st].x() - c_.step_length + 2 * c_.step_length * std::clamp(r.phase, 0.0, kLiftHold) / kLandPhase;
        vx = std::min(vx, c_.speed * std::clamp(1.0 - (on_time - s.f[sw].x() - kLagFree) / kLagSpan, 0.0, 1.0));
      }
      // the pelvis height: between the stance foot's level and the foothold's
      const double la = level_st, lb = r.foothold.z() - geometry_.sole_depth();
      const double xa = s.f[st].x() + kSoleCentre, xb = x + kSoleCentre;
      const double f = xb - xa > 0.05 ? std::clamp((s.p.x() - xa) / (xb - xa), 0.0, 1.0) : 1.0;
      z_goal = (xb - xa > 0.05 ? la + f * (lb - la) : std::max(la, lb)) + c_.base_height;
      z_goal = std::min(z_goal, reach_height(s.f[st], r.stance, s.p.x(), s.p.y()));
      const double ramp = smoother(std::clamp((r.phase - 0.3) / 0.5, 0.0, 1.0));
      z_goal = std::min(z_goal, reach_height(r.foothold, 1 - r.stance, s.p.x(), s.p.y()) + (1 - ramp) * 0.3);
    } else {
      const double lb = ground_level(h, s.f[sw].x(), s.f[sw].y());
      const double xa = s.f[st].x() + kSoleCentre, xb = s.f[sw].x() + kSoleCentre;
      const double f = std::abs(xb - xa) > 0.05 ? std::clamp((s.p.x() - xa) / (xb - xa), 0.0, 1.0) : 0.5;
      z_goal = level_st + f * (lb - level_st) + c_.base_height;
      // (reactive_aware, stepping up: the pelvis stays at the rear foot's level until the rear
      // foot lifts; the front leg raises it in single support)
      if (c_.reactive_aware && steps_up(h, s.f[st], level_st, lb)) z_goal = lb + c_.base_height - kStepUpDrop;
      for (int k = 0; k < 2; ++k) z_goal = std::min(z_goal, reach_height(s.f[static_cast<std::size_t>(k)], k, s.p.x(), s.p.y()));
    }
    vy = std::clamp(vy, -kLateralSpeed, kLateralSpeed);
    const double vz = std::clamp((z_goal - s.p.z()) / kHeightTime, -kHeightSpeed, kHeightSpeed);
    v = Eigen::Vector3d(vx, vy, vz);
    r.speed = s.vx;
    r.velocity = v;
    reading_ = r;
  }

  // the joint targets at tau from now (see command())
  template <class Sim>
  void targets(const Sim& h, const State& s, const Eigen::Vector3d& v, double tau, std::array<double, 12>& q) const {
    const Eigen::Vector3d pelvis = s.p + v * tau;
    const int swing = reading_.single ? 1 - reading_.stance : -1;
    for (int k = 0; k < 2; ++k) {
      double* qk = &q[static_cast<std::size_t>(6 * k)];
      if (k != swing) {
        detail::solve_grounded_leg(h, geometry_, k, cy_, sy_, yaw_, pelvis, s.f[static_cast<std::size_t>(k)].z(), qk);
        continue;
      }
      detail::solve_swing_leg(h.robot(), geometry_, k, s.actual + v * tau, s.R, swing_foot(h, s, v.x(), tau), 0.0, qk);
    }
  }

  // where the swing foot should be tau from now (heading frame)
  template <class Sim>
  Eigen::Vector3d swing_foot(const Sim& h, const State& s, double vx, double tau) const {
    const std::size_t sw = static_cast<std::size_t>(1 - reading_.stance);
    const Eigen::Vector3d& f = s.f[sw];
    const Eigen::Vector3d& goal = reading_.foothold;
    const double window = c_.window_front - c_.window_back;
    const double rate = std::max(vx, kMinSpeed) / window;  // du/dt
    const double u = reading_.phase;
    const double sole = geometry_.sole_depth();
    const double under = ground_level(h, f.x(), f.y());
    // over: towards the foothold so as to reach it at kLandPhase, once the foot is off the ground
    const double go = std::max(kMinGo, (kLandPhase - u) / rate);
    // (reactive_aware: the ground the sole is about to pass over, up to kAhead on towards the
    // foothold, holds it back until it is half the clearance above that too, and it rises to
    // clear the highest ground between it and the foothold, as well as the two levels)
    double near = under, path = under;
    if (c_.reactive_aware) {
      const Eigen::Vector2d d = goal.head<2>() - f.head<2>();
      const double dist = d.norm();
      if (dist > 1e-6) {
        Eigen::Vector3d to = f;
        to.head<2>() += d * (std::min(kAhead, dist) / dist);
        near = std::max(near, detail::sole_path_top(h, cy_, sy_, f, to));
        path = std::max(path, detail::sole_path_top(h, cy_, sy_, f, goal));
      }
    }
    const double up = std::clamp((f.z() - sole - near) / (0.5 * c_.clearance), 0.0, 1.0);
    Eigen::Vector2d vxy = (goal.head<2>() - f.head<2>()) / go * up;
    const double n = vxy.norm(), top = 1.5 * c_.swing_speed;
    if (n > top) vxy *= top / n;
    Eigen::Vector3d p = f;
    p.head<2>() += vxy * tau;
    // up: the height along the phase's profile (rise, hold, come down, then slowly on)
    const double clear = std::max(path, goal.z() - sole) + sole + c_.clearance;
    const double ut = u + rate * tau;
    double z = 0;
    if (ut < kRise) {
      // (from a lift the harness takes as a lift-off at once: a pelvis that waits over the
      // window's start is not left with a swing that never begins)
      const double from = under + sole + kLiftStart;
      z = from + (clear - from) * smoother(std::clamp(ut / kRise, 0.0, 1.0));
    } else if (ut < kLandPhase - kDescent) {
      z = clear;
    } else if (ut < kLandPhase) {
      z = clear + (goal.z() + kApproach - clear) * smoother((ut - (kLandPhase - kDescent)) / kDescent);
    } else {
      z = goal.z() + kApproach - kApproachSpeed * (ut - kLandPhase) / rate;
    }
    // (and before the landing phase, not below swing_floor over the ground under it: over a
    // crest the descent to a lower foothold would otherwise put the foot down short of it)
    if (c_.swing_floor > 0 && ut < kLandPhase) z = std::max(z, under + sole + c_.swing_floor);
    // (reactive_aware: and over the ground just ahead, until the foot is over its foothold)
    if (c_.reactive_aware && (goal.head<2>() - f.head<2>()).norm() > kOver) z = std::max(z, near + sole + c_.swing_floor);
    p.z() = z;
    return p;
  }

  static constexpr double kSoleCentre = 0.035;  ///< the sole's middle ahead of the foot frame (m)
  // (reactive_aware)
  static constexpr double kAhead = 0.08;       ///< the swing's look ahead (m)
  static constexpr double kOver = 0.02;        ///< the swing held above the ground ahead until this near its foothold (m)
  static constexpr double kStretch = 0.03;     ///< in double support the rear foot lifts where its leg would not carry the pelvis this much further (m)
  static constexpr double kAwareLagFree = 0.03, kAwareLagSpan = 0.1;  ///< the whole swing's timing (m, as kLagFree)
  static constexpr double kRiser = 0.05;       ///< a step up or an edge: a drop of more than this (m)
  static constexpr double kLevelSole = 0.03;   ///< a tread: the ground under a sole within this (m)
  static constexpr double kEdgeClear = 0.04;   ///< a foothold moved this far on from an edge just behind its sole (m)
  static constexpr double kStepUpDrop = 0.06;  ///< stepping up, the pelvis this far below base_height over the lower foot (m)
  static constexpr double kUpSpeed = 0.4;      ///< and in single support on the higher foot, at least this fast (m/s)
  static constexpr double kUpPhase = 0.5;      ///< up to this u
  static constexpr double kTie = 0.02;              ///< feet closer than this along the heading are side by side (m)
  static constexpr double kTieY = 0.01;             ///< and the pelvis this close to their middle is centred (m)
  static constexpr double kMinShift = 0.05;         ///< the double support's shift takes at least this much of x (m)
  static constexpr double kReadyX = 0.0;            ///< m
  static constexpr double kShiftTolerance = 0.015;  ///< the sideways shift done within this (m)
  static constexpr double kWait = 0.03;             ///< past the front window, the pelvis stops within this (m)
  static constexpr double kHoldTime = 0.05, kHoldSpeed = 0.3;  ///< beyond the stop, pulled back (s, m/s)
  static constexpr double kLiftHold = 0.5;  ///< with the swing foot still down, the pelvis stops at this u
  static constexpr double kLagFree = 0.08, kLagSpan = 0.2;  ///< a swing behind its time by more than kLagFree slows
                                                            ///< the pelvis, to rest at kLagFree + kLagSpan (m)
  static constexpr double kLateralTime = 0.05, kLateralSpeed = 1.0;  ///< s, m/s
  static constexpr double kHeightTime = 0.1, kHeightSpeed = 0.5;     ///< s, m/s
  static constexpr double kMinSpeed = 0.1;          ///< the swing's timing at least at this pelvis speed (m/s)
  static constexpr double kMinGo = 0.04;            ///< s
  static constexpr double kLandPhase = 0.85;        ///< the swing reaches its foothold at this u
  static constexpr double kRise = 0.3, kDescent = 0.25;  ///< the profile's shares of u
  static constexpr double kLiftStart = 0.03;  ///< the swing's height at u = 0 (m)
  static constexpr double kApproach = 0.02, kApproachSpeed = 0.2;  ///< m, m/s

  ScriptedGaitConfig c_;
  LegGeometry geometry_;
  double cy_ = 1, sy_ = 0, yaw_ = 0;
  Eigen::Vector3d plan_ = Eigen::Vector3d::Zero();
  Reading reading_;
  detail::TrackingModel model_;
};

}  // namespace cmoe

namespace cmoe {

/// Which gait a controller slot runs: the scripted gait's clock and plan, or the reactive
/// gait's reading of the state.
enum class GaitKind { Scripted, Reactive };

inline const char* to_string(GaitKind k) { return k == GaitKind::Scripted ? "scripted" : "reactive"; }

inline bool gait_kind_from_string(const std::string& s, GaitKind& out) noexcept {
  for (GaitKind k : {GaitKind::Scripted, GaitKind::Reactive}) {
    if (s == to_string(k)) {
      out = k;
      return true;
    }
  }
  return false;
}

/// Either gait behind one interface (the benchmark's gait controller, the imitation expert's
/// teacher): reset(), command(), replan(), planned_pelvis(), heading(), as each gait has them.
class WalkingGait {
 public:
  explicit WalkingGait(ScriptedGaitConfig c = {}, GaitKind kind = GaitKind::Scripted)
      : kind_(kind), scripted_(c), reactive_(c) {}
  GaitKind kind() const noexcept { return kind_; }
  const ScriptedGaitConfig& config() const noexcept { return scripted_.config(); }

  template <class Sim>
  void reset(const Sim& h) {
    if (kind_ == GaitKind::Scripted) {
      scripted_.reset(h);
    } else {
      reactive_.reset(h);
    }
  }
  template <class Sim>
  void command(const Sim& h, JointCommand& cmd) {
    if (kind_ == GaitKind::Scripted) {
      scripted_.command(h, cmd);
    } else {
      reactive_.command(h, cmd);
    }
  }
  template <class Sim>
  void replan(const Sim& h) {
    if (kind_ == GaitKind::Scripted) scripted_.replan(h);
  }
  Eigen::Vector3d planned_pelvis() const {
    return kind_ == GaitKind::Scripted ? scripted_.planned_pelvis() : reactive_.planned_pelvis();
  }
  double heading() const noexcept { return kind_ == GaitKind::Scripted ? scripted_.heading() : reactive_.heading(); }
  const detail::TrackingModel& tracking_model() const noexcept {
    return kind_ == GaitKind::Scripted ? scripted_.tracking_model() : reactive_.tracking_model();
  }

  /// The gait of each kind (only the one of kind() runs).
  const ScriptedGait& scripted() const noexcept { return scripted_; }
  const ReactiveGait& reactive() const noexcept { return reactive_; }

 private:
  GaitKind kind_;
  ScriptedGait scripted_;
  ReactiveGait reactive_;
};

}  // namespace cmoe
