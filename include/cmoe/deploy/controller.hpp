// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The real-time policy controller a robot's control software includes: one `step` per policy
/// tick (50 Hz for the paper's policy) from raw measurements to PD targets.
///
///   measurements  IMU angular velocity (base frame) and orientation (w, x, y, z), joint
///                 positions and velocities in the robot's order, the velocity command
///                 (v_x, v_y, yaw rate), the latest elevation grid with its time stamp
///   observation   through the PolicySpec: the 45-value frame (command x [2, 2, 0.25], angular
///                 velocity x 0.25, projected gravity, q - q0, q̇ x 0.05, the last action), the
///                 10-frame history newest first (filled with the first frame after a reset),
///                 the 77 heights x 5, clipped to +-observation_clip; joints matched by name
///   policy        the actor-critic's act(): both estimators, the gate, the experts (batch 1)
///   command       q* = q0 + action_scale a (a clipped to +-action_clip, and fed back as the
///                 next frame's last action), clamped to the joint limits, with the spec's kp
///                 and kd, in the robot's order; q̇* and τ_ff zero
///
/// `step` is noexcept, allocates nothing (a test counts) and does a bounded amount of work.
/// Every input is checked each tick: a NaN or Inf anywhere, a missing joint or height array, an
/// orientation that is not a unit quaternion, an elevation grid older than `max_map_age` (or
/// from the future), and a non-finite network output are faults. A fault is counted (per kind,
/// `ControllerStats`), reported in the output's `faults` bits, and answered with a defined safe
/// command: the last safe targets held for `hold_ticks`, then a damping command (kp 0, kd
/// `damping_kd`, targets at the measured positions where they are finite); before any good tick
/// it damps at once. Faults latch: the controller stays safe until `reset()` (a robot that has
/// seen garbage does not resume walking on its own), which also clears the history.
///
/// The same PolicySpec and observation build the training task uses (sim/locomotion_task.hpp):
/// a test feeds the harness's measurements to a controller and to the task and requires the
/// same observation and the same targets.

#include "cmoe/core/config.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/deploy/policy_spec.hpp"
#include "cmoe/policy/actor_critic.hpp"
#include "cmoe/robot/description.hpp"
#include "cmoe/robot/robot_state.hpp"

CMOE_EIGEN_INCLUDE_BEGIN  // GCC bug 105593, see core/types.hpp
#include <Eigen/Core>
CMOE_EIGEN_INCLUDE_END

#include <algorithm>  // clamp, copy
#include <array>      // array
#include <cmath>      // isfinite, abs
#include <cstdint>    // uint32_t, uint64_t
#include <memory>     // shared_ptr
#include <string>     // string
#include <utility>    // move
#include <vector>     // vector

namespace cmoe {

/// Where an elevation grid's values are: x outer (index ix cols + iy, the policy's order) or y
/// outer (index iy rows + ix, an image's row-major order with a row per y).
enum class GridOrder { XOuter, YOuter };

struct ControllerConfig {
  /// The robot's joint order (its motor order, e.g. a LowState's), matched to the spec's by
  /// name; empty: the spec's own order.
  std::vector<std::string> robot_joint_names;
  GridOrder grid_order = GridOrder::XOuter;
  double max_map_age = 0.2;      ///< s: an older elevation grid is a fault
  double quat_tolerance = 0.05;  ///< | |q| - 1 | beyond this is a fault
  long hold_ticks = 25;          ///< ticks the last safe targets are held before damping (0.5 s)
  double damping_kd = 5.0;       ///< N m s / rad, the damping command's gain
};

inline Status validate(const ControllerConfig& c) {
  if (!(c.max_map_age > 0 && std::isfinite(c.max_map_age)))
    return make_error(ErrorCode::OutOfRange, "max_map_age", "> 0 and finite", std::to_string(c.max_map_age));
  if (!(c.quat_tolerance > 0 && c.quat_tolerance < 1))
    return make_error(ErrorCode::OutOfRange, "quat_tolerance", "in (0, 1)", std::to_string(c.quat_tolerance));
  if (c.hold_ticks < 0) return make_error(ErrorCode::OutOfRange, "hold_ticks", ">= 0", std::to_string(c.hold_ticks));
  if (!(c.damping_kd >= 0 && std::isfinite(c.damping_kd)))
    return make_error(ErrorCode::OutOfRange, "damping_kd", ">= 0 and finite", std::to_string(c.damping_kd));
  return {};
}

/// One tick's inputs. The arrays are the caller's (not copied beyond the tick): joints in the
/// robot's order (ControllerConfig::robot_joint_names), heights rows x cols metres in the
/// config's grid order, in the spec's height frame.
struct Measurement {
  Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();  ///< base frame (rad/s)
  Eigen::Vector4d quat_wxyz = Eigen::Vector4d(1, 0, 0, 0);     ///< base to world
  const double* joint_positions = nullptr;                     ///< rad
  const double* joint_velocities = nullptr;                    ///< rad/s
  Eigen::Vector3d command = Eigen::Vector3d::Zero();           ///< v_x, v_y (m/s), yaw rate (rad/s)
  const float* heights = nullptr;                              ///< rows x cols (m)
  double heights_time = 0;                                     ///< when the grid was taken (s)
  double time = 0;                                             ///< now, on the same clock (s)
};

/// Fault bits (ControllerOutput::faults) and the index of each one's counter.
enum ControllerFault : std::uint32_t {
  kFaultImu = 1u << 0,       ///< angular velocity or orientation non-finite, or not a unit quaternion
  kFaultJoints = 1u << 1,    ///< joint positions or velocities missing or non-finite
  kFaultCommand = 1u << 2,   ///< the velocity command non-finite
  kFaultHeights = 1u << 3,   ///< the elevation grid missing or non-finite
  kFaultStaleMap = 1u << 4,  ///< the grid older than max_map_age (or time-stamped ahead of now)
  kFaultOutput = 1u << 5,    ///< the network's action non-finite
};
inline constexpr int kControllerFaultKinds = 6;

enum class ControllerMode {
  Running,  ///< the policy's targets
  Holding,  ///< a fault: the last safe targets, for hold_ticks
  Damping,  ///< a fault: kp 0, kd damping_kd
};

inline const char* to_string(ControllerMode m) noexcept {
  switch (m) {
    case ControllerMode::Running: return "running";
    case ControllerMode::Holding: return "holding";
    case ControllerMode::Damping: return "damping";
  }
  return "?";
}

/// One tick's command, in the robot's joint order (what a Unitree LowCmd carries per motor).
struct ControllerOutput {
  Vector<double> q;       ///< position targets (rad)
  Vector<double> qd;      ///< velocity targets (rad/s): 0
  Vector<double> kp, kd;  ///< gains
  Vector<double> tau_ff;  ///< feed-forward torques (N m): 0
  ControllerMode mode = ControllerMode::Damping;
  std::uint32_t faults = 0;  ///< this tick's ControllerFault bits (0 on a good tick)
};

struct ControllerStats {
  std::uint64_t ticks = 0;           ///< step() calls since construction
  std::uint64_t good_ticks = 0;      ///< ticks that ran the policy
  std::uint64_t faulted_ticks = 0;   ///< ticks with at least one fault
  std::array<std::uint64_t, kControllerFaultKinds> by_kind{};  ///< per fault bit
  std::uint64_t resets = 0;
};

/// The controller (see the file comment). Build it with `PolicyController::create`.
class PolicyController {
 public:
  /// One policy tick: the command for the robot (see the file comment). noexcept, no allocation.
  CMOE_REALTIME const ControllerOutput& step(const Measurement& m) noexcept {
    ++stats_.ticks;
    const std::uint32_t f = check(m);
    if (f != 0 || latched_) {
      fault(f, m);
      return out_;
    }
    build_observation(m);
    const auto a = act(*model_, ws_, obs_);
    bool finite = true;
    for (Index i = 0; i < n_; ++i) finite = finite && std::isfinite(a(i));
    if (!finite) {
      fault(kFaultOutput, m);
      return out_;
    }
    const RobotDescription& r = spec_.robot;
    for (Index i = 0; i < n_; ++i) {
      const JointSpec& j = r.joints[static_cast<std::size_t>(i)];
      const double ai = std::clamp(static_cast<double>(a(i)), -r.action_clip, r.action_clip);
      last_action_(i) = ai;
      target_(i) = std::clamp(j.default_position + r.action_scale * ai, j.lower, j.upper);
    }
    ++stats_.good_ticks;
    started_ = true;
    hold_left_ = hold_ticks_;
    for (Index i = 0; i < n_; ++i) {  // policy order -> robot order
      const Index k = robot_of_policy_[static_cast<std::size_t>(i)];
      out_.q(k) = target_(i);
      out_.kp(k) = kp_(i);
      out_.kd(k) = kd_(i);
    }
    out_.qd.setZero();
    out_.tau_ff.setZero();
    out_.mode = ControllerMode::Running;
    out_.faults = 0;
    safe_q_ = out_.q;
    return out_;
  }

  /// Builds a controller for `model` under `spec` (all allocation happens here). Errors name
  /// what does not fit: an invalid spec or config, a model whose observation is not the spec's,
  /// robot joint names that do not match the spec's.
  static Result<PolicyController> create(PolicySpec spec, std::shared_ptr<const ActorCritic<float>> model,
                                         ControllerConfig config = {});

  /// Clears the history and a latched fault: the next good tick starts afresh (its frame fills
  /// the history, the last action is zero), as an episode does in training.
  void reset() noexcept {
    first_ = true;
    latched_ = false;
    last_action_.setZero();
    ++stats_.resets;
  }

  const PolicySpec& spec() const noexcept { return spec_; }
  const ControllerConfig& config() const noexcept { return config_; }
  const ControllerStats& stats() const noexcept { return stats_; }
  const ControllerOutput& output() const noexcept { return out_; }
  /// The actor observation of the last good tick (527 for the paper's spec).
  const Vector<float>& observation() const noexcept { return obs_; }
  /// The gate weights and the action (policy order, before the clip) of the last good tick.
  auto gate_weights() const noexcept { return cmoe::gate_weights(ws_); }
  auto action() const noexcept { return action_mean(ws_); }
  /// The clipped action fed back as the next frame's last action (policy order).
  const Vector<double>& last_action() const noexcept { return last_action_; }
  bool latched() const noexcept { return latched_; }

 private:
  PolicyController() = default;

  // the fault bits of a tick's inputs
  std::uint32_t check(const Measurement& m) const noexcept {
    std::uint32_t f = 0;
    const double qn = m.quat_wxyz.norm();
    if (!m.angular_velocity.allFinite() || !std::isfinite(qn) || std::abs(qn - 1.0) > config_.quat_tolerance) f |= kFaultImu;
    if (m.joint_positions == nullptr || m.joint_velocities == nullptr) {
      f |= kFaultJoints;
    } else {
      for (Index k = 0; k < n_; ++k)
        if (!std::isfinite(m.joint_positions[k]) || !std::isfinite(m.joint_velocities[k])) f |= kFaultJoints;
    }
    if (!m.command.allFinite()) f |= kFaultCommand;
    if (m.heights == nullptr) {
      f |= kFaultHeights;
    } else {
      for (Index i = 0; i < n_heights_; ++i)
        if (!std::isfinite(m.heights[i])) f |= kFaultHeights;
    }
    const double age = m.time - m.heights_time;
    if (!(age >= 0 && age <= config_.max_map_age)) f |= kFaultStaleMap;
    return f;
  }

  // the observation of a good tick into obs_ (history shifted, this frame newest)
  void build_observation(const Measurement& m) noexcept {
    const ObservationConfig& o = spec_.observation;
    const RobotDescription& r = spec_.robot;
    for (Index i = 0; i < n_; ++i) {  // robot order -> policy order
      const Index k = robot_of_policy_[static_cast<std::size_t>(i)];
      q_(i) = m.joint_positions[k];
      qd_(i) = m.joint_velocities[k];
    }
    const Eigen::Vector3d g = projected_gravity_wxyz(m.quat_wxyz);
    Index at = 0;
    frame_(at++) = m.command.x() * o.command_lin_vel_scale;
    frame_(at++) = m.command.y() * o.command_lin_vel_scale;
    frame_(at++) = m.command.z() * o.command_yaw_rate_scale;
    for (int i = 0; i < 3; ++i) frame_(at++) = m.angular_velocity(i) * o.ang_vel_scale;
    for (int i = 0; i < 3; ++i) frame_(at++) = g(i) * o.gravity_scale;
    for (Index i = 0; i < n_; ++i) frame_(at++) = (q_(i) - r.joints[static_cast<std::size_t>(i)].default_position) * o.dof_pos_scale;
    for (Index i = 0; i < n_; ++i) frame_(at++) = qd_(i) * o.dof_vel_scale;
    for (Index i = 0; i < n_; ++i) frame_(at++) = last_action_(i) * o.action_scale;
    const Index F = frame_size_, H = o.history;
    if (first_) {
      for (Index k = 0; k < H; ++k) obs_.segment(k * F, F) = frame_.cast<float>();
      first_ = false;
    } else {
      for (Index k = H - 1; k > 0; --k) obs_.segment(k * F, F) = obs_.segment((k - 1) * F, F);
      obs_.head(F) = frame_.cast<float>();
    }
    const float hs = static_cast<float>(o.height_scale);
    const Index rows = o.height_rows, cols = o.height_cols, h0 = H * F;
    for (Index ix = 0; ix < rows; ++ix)
      for (Index iy = 0; iy < cols; ++iy) {
        const Index src = config_.grid_order == GridOrder::XOuter ? ix * cols + iy : iy * rows + ix;
        obs_(h0 + ix * cols + iy) = m.heights[src] * hs;
      }
    const float clip = static_cast<float>(spec_.observation_clip);
    obs_ = obs_.cwiseMax(-clip).cwiseMin(clip);
  }

  // a faulted tick: count it, latch, answer with the safe command
  void fault(std::uint32_t f, const Measurement& m) noexcept {
    if (f != 0) {
      ++stats_.faulted_ticks;
      for (int b = 0; b < kControllerFaultKinds; ++b)
        if (f & (1u << b)) ++stats_.by_kind[static_cast<std::size_t>(b)];
      latched_ = true;
    }
    out_.faults = f;
    out_.qd.setZero();
    out_.tau_ff.setZero();
    if (started_ && hold_left_ > 0) {  // hold the last safe targets with the policy's gains
      --hold_left_;
      out_.q = safe_q_;
      for (Index i = 0; i < n_; ++i) {
        const Index k = robot_of_policy_[static_cast<std::size_t>(i)];
        out_.kp(k) = kp_(i);
        out_.kd(k) = kd_(i);
      }
      out_.mode = ControllerMode::Holding;
      return;
    }
    // damping: no stiffness; the targets where the joints are (or were last held)
    for (Index k = 0; k < n_; ++k) {
      const bool have = m.joint_positions != nullptr && std::isfinite(m.joint_positions[k]);
      out_.q(k) = have ? m.joint_positions[k] : safe_q_(k);
    }
    out_.kp.setZero();
    out_.kd.setConstant(config_.damping_kd);
    out_.mode = ControllerMode::Damping;
  }

  PolicySpec spec_;
  ControllerConfig config_;
  std::shared_ptr<const ActorCritic<float>> model_;
  ActorCriticWorkspace<float> ws_;
  std::vector<Index> robot_of_policy_;  ///< for each policy joint, its index in the robot's order
  Index n_ = 0, n_heights_ = 0, frame_size_ = 0;
  long hold_ticks_ = 0, hold_left_ = 0;
  bool first_ = true, started_ = false, latched_ = false;
  Vector<double> frame_, q_, qd_, last_action_, target_, kp_, kd_;  ///< policy order
  Vector<double> safe_q_;                                           ///< robot order
  Vector<float> obs_;
  ControllerOutput out_;
  ControllerStats stats_;
};

inline Result<PolicyController> PolicyController::create(PolicySpec spec, std::shared_ptr<const ActorCritic<float>> model,
                                                         ControllerConfig config) {
  if (Status s = validate(spec); !s) return s.error();
  if (Status s = validate(config); !s) return s.error();
  if (model == nullptr) return make_error(ErrorCode::InvalidArgument, "model", "a model", "null");
  const ObservationConfig& mo = model->config.observation;
  if (!(mo == spec.observation))
    return make_error(ErrorCode::ShapeMismatch, "observation", "the model's observation config", "the spec's differs",
                      "the spec must be the one the model was trained with");
  const Index n = spec.n_joints();
  std::vector<std::string> robot_names = config.robot_joint_names.empty() ? spec.robot.joint_names() : config.robot_joint_names;
  // target (policy) from source (robot): policy joint i is robot joint source_index[i]
  auto remap = make_joint_remap(robot_names, spec.robot.joint_names());
  if (!remap) return remap.error();
  PolicyController c;
  c.spec_ = std::move(spec);
  c.config_ = std::move(config);
  c.model_ = std::move(model);
  c.ws_ = make_workspace(*c.model_, 1, WorkspaceKind::Inference);
  c.robot_of_policy_ = remap.value().source_index;
  c.n_ = n;
  c.n_heights_ = c.spec_.observation.height_rows * c.spec_.observation.height_cols;
  c.frame_size_ = frame_size_of(c.spec_.observation);
  c.hold_ticks_ = c.config_.hold_ticks;
  for (Vector<double>* v : {&c.q_, &c.qd_, &c.last_action_, &c.target_, &c.kp_, &c.kd_, &c.safe_q_}) *v = Vector<double>::Zero(n);
  c.frame_ = Vector<double>::Zero(c.frame_size_);
  c.obs_ = Vector<float>::Zero(c.spec_.observation.history * c.frame_size_ + c.n_heights_);
  for (Index i = 0; i < n; ++i) {
    const JointSpec& j = c.spec_.robot.joints[static_cast<std::size_t>(i)];
    c.kp_(i) = j.kp;
    c.kd_(i) = j.kd;
    c.safe_q_(c.robot_of_policy_[static_cast<std::size_t>(i)]) = j.default_position;
  }
  for (Vector<double>* v : {&c.out_.q, &c.out_.qd, &c.out_.kp, &c.out_.kd, &c.out_.tau_ff}) *v = Vector<double>::Zero(n);
  c.out_.q = c.safe_q_;
  return c;
}

/// `PolicyController::create`.
inline Result<PolicyController> make_controller(PolicySpec spec, std::shared_ptr<const ActorCritic<float>> model,
                                                ControllerConfig config = {}) {
  return PolicyController::create(std::move(spec), std::move(model), std::move(config));
}

}  // namespace cmoe
