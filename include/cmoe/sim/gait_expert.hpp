// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The scripted gait (sim/scripted_gait.hpp) as a teacher for a policy: at any state it
/// answers with the action a policy would give there, for imitation (DAgger: the learner
/// drives, the expert labels the states it visits).
///
/// A policy's action is one joint target per policy step, tracked by the nominal PD gains;
/// the gait commands torques at every physics step. The label is the held target whose PD
/// torque averages the gait's torques along the gait's own next policy step:
///
///     a_i = mean_k [ q_i(k) + (tau_i(k) + kd_i qd_i(k)) / kp_i - q0_i ] / action_scale
///
/// over the `decimation` physics steps k of a look-ahead, run on a copy of the simulator and
/// of the gait with the gait in command (PD: kp (q* - q) - kd qd = tau at q(k), qd(k)).
/// Measured on the training task (`cmoe_reward_probe`, flat runway): the labels as actions
/// walk episodes of 404 steps at 0.49 m/s against the gait's own 456 at 0.52 m/s; the torque
/// at the start of the step held instead gives 239 steps at 0.40 m/s (docs/results.md).
///
/// Between labels the expert follows the simulator whoever drives it: observe() runs the
/// gait's command for every physics step (its clock and its footholds advance) and discards
/// it. The gait plans its pelvis ahead; where the pelvis that drives it is more than
/// `replan_distance` from the plan (a learner that stands, lags or falls), the expert takes
/// the plan up from the state as it is, so that its labels stay the ones of a walk that could
/// go on from there. `ExpertReplan::Restart` (the default) starts the gait from the beginning,
/// with the settling double support of an episode's start; `Continue` keeps the gait's
/// stepping phase and footholds (ScriptedGait::replan()), and restarts only where the robot
/// has turned more than `max_heading_error` from the gait's heading. Neither is a way back to
/// the walk from every state: the gait has no balance feedback, and with either most policies
/// trained on the labels shuffle rather than walk (docs/results.md). Under either, the
/// gait's stepping phase runs on its clock: past half a swing, a swing foot the robot never
/// lifted counts as landed where it stands, so at a robot that stands the labels move from
/// one foot to the other. `gait.lift_wait` (ScriptedGaitConfig) makes the phase wait for the
/// robot's foot instead. reset() after every episode start.
///
/// `label = ExpertLabel::Targets` asks the joints for the gait's targets instead of its torques:
///
///     a_i = mean_k [ q*_i(k) + (kd_i qd*_i(k) + f_i(k)) / kp_i - q0_i ] / action_scale
///     f = g + H (qdd* + 2 w (qd* - qd) + w^2 (q* - q))
///
/// with q*, qd*, qdd* the joint targets, rates and accelerations the gait tracks at physics
/// step k of the look-ahead, H its leg's joint-space inertia and g the legs' static load it
/// feeds forward (detail::TrackingModel), and w = `label_bandwidth`. The held action then gives
/// the PD torque kp (q* - q) + kd (qd* - qd) + f: the gait's targets tracked at the nominal
/// gains with the gait's feed-forward and feedback of bandwidth w on top, where the torque
/// labels carry the gait's own feedback at `tracking_bandwidth`, which turns a joint's error
/// from its target into (tracking bandwidth)^2 H / kp of label. Measured (`cmoe_reward_probe
/// --expert-label targets`, docs/results.md): with w = 0 the reactive gait's targets do not walk
/// at the nominal gains; from w = 20 rad/s the labels walk as the torque labels do.
///
/// `label = ExpertLabel::Shooting` chooses the held target by what it does rather than by what
/// the gait commands. The look-ahead above ends at the gait's joint positions q^g and rates
/// qd^g after the step; the label is the held action a whose own step, run on a copy of the
/// simulator through the nominal PD, ends closest to them:
///
///     a = argmin |q(a) - q^g|^2 + T^2 |qd(a) - qd^g|^2,   T = policy step / 2
///
/// (T turns a rate error into the position error it makes over half the next step), found by
/// Gauss-Newton from the torque label with a finite-difference Jacobian (one step of each
/// joint's target nudged), `shooting_iterations` times, each iteration kept only where it
/// lowers the cost. The torque label matches the gait's mean torque along the gait's path,
/// which a held target does not follow; this one matches where the step ends. It costs
/// (1 + 13 x iterations) look-aheads of a policy step per label.
///
/// `label_after_delay` works any of these labels out from where the task's action delay
/// leaves the robot. With a delay of d physics steps (LocomotionTask::action_delay()) the
/// previous action's targets hold for the first d steps of a policy step, and the new action
/// holds from there to d steps into the next one: the look-ahead then starts from a copy of
/// the simulator run d steps with the previous action held (the gait following, as observe()
/// would), and spans the `decimation` steps the label is held for. Measured as actions
/// (`cmoe_benchmark --controller expert`, docs/results.md): with the task's delay of 0-3
/// steps, the shooting labels after the delay climb stairs more than twice as often as the
/// torque labels.
///
/// The labels jump from one policy step to the next: the computed torque corrects the legs
/// towards the gait's plan at `tracking_bandwidth`, and the plan is not in a policy's
/// observation. On the flat runway the default labels' variance is 0.47 (action units), of
/// which a white part of about 0.07 changes independently from step to step; an MLP fitted
/// from the newest frame and the heights leaves 0.055 of it, from the whole observation 0.042
/// (tools/fit_labels.py, docs/results.md). `label_smoothing` s moves the label towards the
/// action executed at the previous policy step, which the observation shows:
///
///     label = s a_prev + (1 - s) a
///
/// so that the label's step-to-step jumps shrink by (1 - s). (It also carries an error of the
/// executed action into the next label: the labels then bear noise less well.)

#include "cmoe/core/angle.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/robot/description.hpp"
#include "cmoe/sim/adapter.hpp"
#include "cmoe/sim/reactive_gait.hpp"
#include "cmoe/sim/scripted_gait.hpp"

#include <algorithm>    // clamp
#include <cmath>        // abs, isfinite
#include <string>       // string, to_string
#include <type_traits>  // is_copy_constructible_v

namespace cmoe {

/// What a label asks the joints for (see the file comment): the torque the gait commands, or
/// the joint targets it tracks, with its feed-forward, or the held target whose step ends where
/// the gait's does.
enum class ExpertLabel { Torque, Targets, Shooting };

inline const char* to_string(ExpertLabel l) {
  return l == ExpertLabel::Torque ? "torque" : l == ExpertLabel::Targets ? "targets" : "shooting";
}

inline bool expert_label_from_string(const std::string& s, ExpertLabel& out) noexcept {
  for (ExpertLabel l : {ExpertLabel::Torque, ExpertLabel::Targets, ExpertLabel::Shooting}) {
    if (s == to_string(l)) {
      out = l;
      return true;
    }
  }
  return false;
}

/// How the expert takes up a plan the robot has left (see the file comment).
enum class ExpertReplan { Restart, Continue };

inline const char* to_string(ExpertReplan r) { return r == ExpertReplan::Restart ? "restart" : "continue"; }

inline bool expert_replan_from_string(const std::string& s, ExpertReplan& out) noexcept {
  for (ExpertReplan r : {ExpertReplan::Restart, ExpertReplan::Continue}) {
    if (s == to_string(r)) {
      out = r;
      return true;
    }
  }
  return false;
}

struct GaitExpertConfig {
  ScriptedGaitConfig gait = terrain_aware_gait();
  double replan_distance = 0.1;     ///< pelvis from the plan (m) beyond which the plan is taken up again
  ExpertReplan replan = ExpertReplan::Restart;
  double max_heading_error = 0.35;  ///< Continue: turned further than this (rad), it restarts
  double label_smoothing = 0.0;     ///< s in [0, 0.95]: the label's share of the previous action (see the file comment)
  /// The teacher: the scripted gait (its clock and plan), or the reactive gait with the same
  /// configuration (sim/reactive_gait.hpp: the command made from the state each step, so the
  /// labels depend on the state alone; `replan`, `replan_distance` and `gait.lift_wait` then
  /// have nothing to act on).
  GaitKind gait_kind = GaitKind::Scripted;
  /// The label: the held target whose PD torque averages the gait's torques (Torque), or the
  /// gait's own joint targets, rates and feed-forward through the PD (Targets; see the file
  /// comment), or the held target whose step ends nearest the gait's (Shooting).
  ExpertLabel label = ExpertLabel::Torque;
  double label_bandwidth = 0.0;  ///< Targets: w, the label's own feedback on the targets, on top of the PD's (rad/s)
  Index shooting_iterations = 2;  ///< Shooting: Gauss-Newton iterations, in [1, 10]
  /// Any label: worked out from the state the task's action delay leads to (the previous
  /// action held for the delay's physics steps), where this label takes over, rather than
  /// from the policy step's start (see the file comment).
  bool label_after_delay = false;
};

inline Status validate(const GaitExpertConfig& c) {
  if (Status s = validate(c.gait); !s) return s;
  if (!(c.replan_distance > 0 && c.replan_distance <= 1))
    return make_error(ErrorCode::OutOfRange, "replan_distance", "in (0, 1] m", std::to_string(c.replan_distance));
  if (!(c.max_heading_error > 0 && c.max_heading_error <= 3.2))
    return make_error(ErrorCode::OutOfRange, "max_heading_error", "in (0, 3.2] rad", std::to_string(c.max_heading_error));
  if (!(c.label_smoothing >= 0 && c.label_smoothing <= 0.95))
    return make_error(ErrorCode::OutOfRange, "label_smoothing", "in [0, 0.95]", std::to_string(c.label_smoothing));
  if (!(c.label_bandwidth >= 0 && c.label_bandwidth <= 200))
    return make_error(ErrorCode::OutOfRange, "label_bandwidth", "in [0, 200] rad/s", std::to_string(c.label_bandwidth));
  if (!(c.shooting_iterations >= 1 && c.shooting_iterations <= 10))
    return make_error(ErrorCode::OutOfRange, "shooting_iterations", "in [1, 10]", std::to_string(c.shooting_iterations));
  return {};
}

template <class Sim>
class GaitExpert {
  static_assert(is_gait_model_v<Sim>, "GaitExpert: the simulator must be a gait model (see is_gait_model_v)");
  static_assert(std::is_copy_constructible_v<Sim>, "GaitExpert: the look-ahead runs on a copy of the simulator");

 public:
  /// The configuration is taken as given (validate() it first).
  explicit GaitExpert(GaitExpertConfig c = {}) : c_(c), gait_(c.gait, c.gait_kind), look_gait_(c.gait, c.gait_kind) {}
  const GaitExpertConfig& config() const noexcept { return c_; }

  /// After the simulator's episode start.
  void reset(const Sim& sim) { gait_.reset(sim); }

  /// Advances the gait through one physics step of the simulator (call it before every physics
  /// step, like a controller; `scratch` receives the gait's command, which is not applied).
  void observe(const Sim& sim) {
    if (scratch_.size() != 12) scratch_ = JointCommand::zeros(12);
    const BasePose bp = sim.base_pose();
    // (false for a NaN yaw)
    const bool facing = std::abs(wrap_to_pi(yaw_wxyz(bp.quat_wxyz) - gait_.heading())) <= c_.max_heading_error;
    if (gait_.kind() == GaitKind::Reactive) {
      // no plan to leave: only a robot that has turned away from the gait's heading makes it
      // take the heading again
      if (!facing) {
        gait_.reset(sim);
        ++restarts_;
        ++replans_;
      }
    } else if (!((gait_.planned_pelvis() - bp.position).norm() <= c_.replan_distance)) {
      if (c_.replan == ExpertReplan::Continue && facing) {
        gait_.replan(sim);
      } else {
        gait_.reset(sim);
        ++restarts_;
      }
      ++replans_;
    }
    gait_.command(sim, scratch_);
  }
  /// Times the plan was taken up again since construction (restarts included).
  Index replans() const noexcept { return replans_; }
  /// Of those, the times the gait was started from the beginning.
  Index restarts() const noexcept { return restarts_; }

  /// The label at the simulator's state (12 actions in the adapter's joint order, finite,
  /// within the robot's action clip): see the file comment. `robot` is the description whose
  /// PD gains, default pose, action scale and decimation the task uses. `previous`, when given,
  /// is the action executed at the previous policy step (12: the task's RobotState::action),
  /// taken within the action clip, towards which `label_smoothing` moves the label (a
  /// non-finite entry leaves its joint's label); without it, or with label_smoothing 0, the
  /// label is the gait's alone. `delay` is the task's action delay (physics steps for which
  /// `previous` still holds, LocomotionTask::action_delay()); with `label_after_delay` the
  /// label is worked out from the state after them (see the file comment), otherwise it is
  /// not used.
  void label(const Sim& sim, const RobotDescription& robot, VectorRef<double> action,
             const Vector<double>* previous = nullptr, Index delay = 0) {
    CMOE_ASSERT(action.size() == 12 && robot.n_joints() == 12, "GaitExpert::label: 12 joints");
    CMOE_ASSERT(delay >= 0, "GaitExpert::label: a delay of no physics steps or more");
    if (scratch_.size() != 12) scratch_ = JointCommand::zeros(12);
    look_gait_ = gait_;
    const Sim* from = &sim;
    if (c_.label_after_delay && previous != nullptr && delay > 0) {
      // the previous action's part of the step is already committed: run it, the gait
      // following, and label from where it ends
      CMOE_ASSERT(previous->size() == 12, "GaitExpert::label: 12 previous actions");
      Eigen::Matrix<double, 12, 1> p;
      for (Index i = 0; i < 12; ++i) {
        const double v = (*previous)(i);
        p(i) = std::isfinite(v) ? std::clamp(v, -robot.action_clip, robot.action_clip) : 0.0;
      }
      set_held(robot, p);
      start_sim_ = sim;
      for (Index k = 0; k < std::min(delay, robot.decimation); ++k) {
        look_gait_.command(start_sim_, scratch_);
        start_sim_.set_joint_command(held_);
        start_sim_.step();
      }
      from = &start_sim_;
    }
    look_sim_ = *from;
    action.setZero();
    for (Index k = 0; k < robot.decimation; ++k) {
      look_gait_.command(look_sim_, scratch_);
      look_sim_.joint_positions(q_);
      look_sim_.joint_velocities(qd_);
      if (c_.label == ExpertLabel::Targets) {
        // the target, its rate and the feed-forward through the nominal PD (see the file
        // comment); the feed-forward uses the targets' accelerations with the label's own
        // feedback, worked out once for the step
        const detail::TrackingModel& m = look_gait_.tracking_model();
        const double w = c_.label_bandwidth;
        for (Index i = 0; i < 12; ++i)
          acc_(i) = m.qdd[static_cast<std::size_t>(i)] + 2 * w * (scratch_.qd(i) - qd_(i)) + w * w * (scratch_.q(i) - q_(i));
        for (Index i = 0; i < 12; ++i) {
          const JointSpec& j = robot.joints[static_cast<std::size_t>(i)];
          const int leg = static_cast<int>(i / 6);
          double ff = m.load[static_cast<std::size_t>(i)];
          for (int c = 0; c < 6; ++c) ff += m.H[static_cast<std::size_t>(leg)](i - 6 * leg, c) * acc_(6 * leg + c);
          action(i) += scratch_.q(i) + (j.kd * scratch_.qd(i) + ff) / j.kp - j.default_position;
        }
      } else {
        // the torque the gait commands, its own PD part included (zero for its torque commands)
        for (Index i = 0; i < 12; ++i) {
          const JointSpec& j = robot.joints[static_cast<std::size_t>(i)];
          const double tau = scratch_.kp(i) * (scratch_.q(i) - q_(i)) + scratch_.kd(i) * (scratch_.qd(i) - qd_(i)) +
                             scratch_.tau_ff(i);
          action(i) += q_(i) + (tau + j.kd * qd_(i)) / j.kp - j.default_position;
        }
      }
      look_sim_.set_joint_command(scratch_);
      look_sim_.step();
    }
    const double k = 1.0 / (static_cast<double>(robot.decimation) * robot.action_scale);
    for (Index i = 0; i < 12; ++i) {
      action(i) = std::isfinite(action(i)) ? std::clamp(action(i) * k, -robot.action_clip, robot.action_clip)
                                           : 0.0;  // (a state the gait cannot answer)
    }
    if (c_.label == ExpertLabel::Shooting) shoot(*from, robot, action);
    const double s = c_.label_smoothing;
    if (previous != nullptr && s > 0) {
      CMOE_ASSERT(previous->size() == 12, "GaitExpert::label: 12 previous actions");
      for (Index i = 0; i < 12; ++i) {
        const double p = (*previous)(i);
        if (std::isfinite(p)) action(i) = s * std::clamp(p, -robot.action_clip, robot.action_clip) + (1 - s) * action(i);
      }
    }
  }

  /// The shooting label's cost (see the file comment) of holding `action` from the
  /// simulator's state for one policy step, against the end of the gait's last look-ahead
  /// (label() with ExpertLabel::Shooting sets it). For tests and diagnostics.
  double shooting_cost(const Sim& sim, const RobotDescription& robot, const Eigen::Matrix<double, 12, 1>& action) {
    Eigen::Matrix<double, 24, 1> r;
    held_step(sim, robot, action, r);
    return r.squaredNorm();
  }

  /// The scripted gait as it follows the simulator (GaitKind::Scripted).
  const ScriptedGait& gait() const noexcept { return gait_.scripted(); }
  /// The teacher of either kind.
  const WalkingGait& teacher() const noexcept { return gait_; }

 private:
  // one policy step from `sim` with `a` held through the nominal PD; r = the end state's
  // distance from the gait's (q_goal_, qd_goal_), rates weighted by half a policy step
  // held_ = the nominal PD command of action `a`, as the task gives it
  void set_held(const RobotDescription& robot, const Eigen::Matrix<double, 12, 1>& a) {
    if (held_.size() != 12) held_ = JointCommand::zeros(12);
    for (Index i = 0; i < 12; ++i) {
      const JointSpec& j = robot.joints[static_cast<std::size_t>(i)];
      held_.q(i) = j.default_position + robot.action_scale * a(i);
      held_.qd(i) = 0;
      held_.kp(i) = j.kp;
      held_.kd(i) = j.kd;
      held_.tau_ff(i) = 0;
    }
  }

  void held_step(const Sim& sim, const RobotDescription& robot, const Eigen::Matrix<double, 12, 1>& a,
                 Eigen::Matrix<double, 24, 1>& r) {
    set_held(robot, a);
    look_sim_ = sim;
    for (Index k = 0; k < robot.decimation; ++k) {
      look_sim_.set_joint_command(held_);
      look_sim_.step();
    }
    look_sim_.joint_positions(q_);
    look_sim_.joint_velocities(qd_);
    const double T = 0.5 * robot.policy_dt();
    r.template head<12>() = q_ - q_goal_;
    r.template tail<12>() = T * (qd_ - qd_goal_);
    for (Index i = 0; i < 24; ++i)
      if (!std::isfinite(r(i))) r(i) = 1e3;  // (a held target the simulator cannot follow)
  }

  // Gauss-Newton on the held action from `action` (the torque label) towards the end of the
  // gait's look-ahead, which look_sim_ holds on entry
  void shoot(const Sim& sim, const RobotDescription& robot, VectorRef<double> action) {
    look_sim_.joint_positions(q_goal_);
    look_sim_.joint_velocities(qd_goal_);
    if (!q_goal_.allFinite() || !qd_goal_.allFinite()) return;  // (the torque label stands)
    const double clip = robot.action_clip;
    constexpr double h = 1e-3;  // the nudge (action units; 0.25 mrad at the G1's scale)
    Eigen::Matrix<double, 12, 1> a = action, trial;
    Eigen::Matrix<double, 24, 1> r, rj;
    Eigen::Matrix<double, 24, 12> J;
    held_step(sim, robot, a, r);
    double cost = r.squaredNorm();
    for (Index it = 0; it < c_.shooting_iterations; ++it) {
      for (Index j = 0; j < 12; ++j) {
        trial = a;
        // nudged inwards at the clip, so that the nudge moves the target
        const double step = a(j) + h <= clip ? h : -h;
        trial(j) += step;
        held_step(sim, robot, trial, rj);
        J.col(j) = (rj - r) / step;
      }
      // Levenberg's damping, small against the Jacobian's scale (a joint whose target moves
      // nothing in the step keeps near its label)
      Eigen::Matrix<double, 12, 12> A = J.transpose() * J;
      const double mu = 1e-3 * (A.trace() / 12) + 1e-12;
      A.diagonal().array() += mu;
      Eigen::Matrix<double, 12, 1> delta = A.ldlt().solve(-J.transpose() * r);
      if (!delta.allFinite()) break;
      // within a trust region of one action unit per joint (a quarter radian at the G1's scale)
      const double m = delta.cwiseAbs().maxCoeff();
      if (m > 1.0) delta /= m;
      trial = (a + delta).cwiseMax(-clip).cwiseMin(clip);
      held_step(sim, robot, trial, rj);
      const double c = rj.squaredNorm();
      if (!(c < cost)) break;
      a = trial;
      r = rj;
      cost = c;
    }
    action = a;
  }

  GaitExpertConfig c_;
  WalkingGait gait_, look_gait_;
  Index replans_ = 0, restarts_ = 0;
  Sim look_sim_, start_sim_;
  JointCommand scratch_, held_;
  Eigen::Matrix<double, 12, 1> q_, qd_, acc_, q_goal_, qd_goal_;
};

}  // namespace cmoe
