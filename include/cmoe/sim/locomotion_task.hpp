// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The locomotion task above any simulator adapter (sim/adapter.hpp): what CMoE's environment
/// does between the policy and the physics, as the authors' humanoid.py does it.
///
/// One `step(action)`: clip the action (+-100); the PD targets q0 + scale a, held for
/// `decimation` physics steps (an optional action delay of 0..k physics steps keeps the previous
/// targets for the first ones); pushes and disturbance forces; then the robot state in stated
/// frames, the reward terms (reward/), terminations — terminated (illegal contact, roll or pitch
/// beyond the tilt limit, falling into a gap) kept apart from truncated (time-out) — and the
/// observations after the step: the 45-value frame pushed into a 10-frame history (newest
/// first, cleared on reset: 10 copies of the first frame), the 77-point elevation map with the
/// height noise (terrain/height_noise.hpp), and the 128-value critic observation.
///
/// Observation noise is the authors': U(-1, 1) times a per-term scale times the term's
/// observation scale (angular velocity 0.2, gravity 0.05, joint positions 0.01, joint
/// velocities 1.5; command and action none). The critic's frame carries the same noise; its
/// heights are the clean map. Commands follow the authors' heading mode: (v_x, v_y, heading)
/// drawn every `resample_seconds`, yaw rate = clip(0.5 wrap(heading - yaw), +-1), |v_xy| below
/// 0.2 set to zero.
///
/// Joints are matched to the robot description by name (robot/description.hpp); the adapter's
/// order may differ.

#include "cmoe/core/angle.hpp"
#include "cmoe/core/rng.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/policy/observation.hpp"
#include "cmoe/reward/reward_set.hpp"
#include "cmoe/reward/terms.hpp"
#include "cmoe/robot/description.hpp"
#include "cmoe/robot/robot_state.hpp"
#include "cmoe/sim/adapter.hpp"
#include "cmoe/terrain/elevation_map.hpp"
#include "cmoe/terrain/generators.hpp"
#include "cmoe/terrain/height_noise.hpp"

#include <algorithm>  // clamp, fill, max
#include <array>      // array
#include <cmath>      // abs, asin, isfinite
#include <string>       // string
#include <type_traits>  // void_t, is_same, decay
#include <utility>      // declval
#include <vector>       // vector

namespace cmoe {

/// Velocity commands (the authors' ranges; "easy" and "hard" environments).
struct CommandConfig {
  double resample_seconds = 10.0;
  double easy_fraction = 0.5;  ///< share of episodes drawn from the easy ranges
  double easy_vx_min = -0.3, easy_vx_max = 1.0, easy_vy = 0.3, easy_heading = 1.6;
  double hard_vx_min = 0.3, hard_vx_max = 1.0;  ///< hard: v_y = 0, heading 0
  double heading_gain = 0.5, yaw_rate_limit = 1.0;
  double zero_below = 0.2;  ///< |v_xy| below this is set to zero
  bool fixed = false;       ///< use `fixed_command` (benchmarks)
  double fixed_vx = 0.8, fixed_vy = 0.0, fixed_heading = 0.0;
};

/// Observation noise: U(-1, 1) x scale x the term's observation scale.
struct ObservationNoiseConfig {
  bool enabled = true;
  double ang_vel = 0.2, gravity = 0.05, dof_pos = 0.01, dof_vel = 1.5;
};

/// Domain randomisation of what the adapter exposes: PD gain factors, pushes, disturbance
/// forces, the initial pose, and the payload where the adapter can change it.
struct RandomizationConfig {
  bool enabled = true;
  double kp_min = 0.9, kp_max = 1.1, kd_min = 0.9, kd_max = 1.1;  ///< per-episode gain factors
  double push_interval_seconds = 16.0;  ///< 0: no pushes
  double push_velocity = 1.0;           ///< a push changes the base xy velocity by U(+-this) (m/s)
  Index disturbance_interval = 8;       ///< policy steps between disturbance draws; 0: none
  double disturbance_force = 30.0;      ///< U(+-this) N on the base, x and y
  double initial_q_scale_min = 0.5, initial_q_scale_max = 1.5;  ///< q0 x U(min, max) at reset
  /// Payload U(min, max) kg per episode, for adapters with `set_payload(double)` (the harness).
  double payload_min = -1.0, payload_max = 2.0;

  /// No random forces on the base and no pushes; the rest of the randomisation as it is
  /// (`--disturbances off` of cmoe_train and cmoe_reward_probe).
  void disable_disturbances() noexcept {
    disturbance_interval = 0;
    push_interval_seconds = 0;
  }
  /// Every episode from the default joint angles, not q0 x U(min, max) (`--start-pose nominal`
  /// of cmoe_train and cmoe_reward_probe).
  void start_nominal() noexcept { initial_q_scale_min = initial_q_scale_max = 1.0; }
  /// Whether the task applies random forces on the base or pushes.
  bool has_disturbances() const noexcept { return enabled && (disturbance_interval > 0 || push_interval_seconds > 0); }
};

namespace detail {
template <class A, class = void>
struct has_set_payload : std::false_type {};
template <class A>
struct has_set_payload<A, std::void_t<decltype(std::declval<A&>().set_payload(0.0))>> : std::true_type {};
}  // namespace detail

/// Terminations.
struct TerminationConfig {
  double tilt_limit = 1.0;        ///< |roll| or |pitch| beyond this (rad) ends the episode
                                  ///< (the code's 1 rad; the paper writes 1 degree, 0.01745)
  bool illegal_contact = true;    ///< a non-foot body touching the terrain ends it
  double gap_fall_height = 0.5;   ///< on gap terrains, the base below spawn ground + this
};

struct TaskConfig {
  ObservationConfig obs;
  ElevationMapConfig map;
  HeightNoiseConfig height_noise = authors_height_noise();
  bool height_noise_enabled = true;
  ObservationNoiseConfig obs_noise;
  CommandConfig commands;
  RandomizationConfig randomization;
  TerminationConfig termination;
  RewardSet rewards = paper_reward_set();
  double episode_seconds = 20.0;
  Index action_delay_max = 3;  ///< physics steps of delay drawn per episode in [0, max]
};

inline Status validate(const TaskConfig& c) {
  if (Status s = validate(c.obs); !s) return s;
  if (Status s = validate(c.map); !s) return s;
  if (Status s = validate(c.height_noise); !s) return s;
  if (Status s = validate(c.rewards); !s) return s;
  if (c.map.size() != c.obs.height_rows * c.obs.height_cols)
    return make_error(ErrorCode::InvalidArgument, "map", "rows x cols = the observation's height grid",
                      std::to_string(c.map.size()));
  if (!(c.episode_seconds > 0 && std::isfinite(c.episode_seconds)))
    return make_error(ErrorCode::OutOfRange, "episode_seconds", "> 0", std::to_string(c.episode_seconds));
  if (c.action_delay_max < 0 || c.action_delay_max > 64)
    return make_error(ErrorCode::OutOfRange, "action_delay_max", "in [0, 64]", std::to_string(c.action_delay_max));
  if (!(c.termination.tilt_limit > 0 && c.termination.tilt_limit <= 3.2))
    return make_error(ErrorCode::OutOfRange, "termination/tilt_limit", "in (0, pi]", std::to_string(c.termination.tilt_limit));
  const CommandConfig& k = c.commands;
  if (!(k.resample_seconds > 0) || !(k.easy_fraction >= 0 && k.easy_fraction <= 1) || !(k.easy_vx_min <= k.easy_vx_max) ||
      !(k.hard_vx_min <= k.hard_vx_max))
    return make_error(ErrorCode::OutOfRange, "commands", "positive interval, ordered ranges, fraction in [0, 1]", "invalid");
  const RandomizationConfig& r = c.randomization;
  if (!(r.payload_min <= r.payload_max && r.payload_min > -30 && std::isfinite(r.payload_max)))
    return make_error(ErrorCode::OutOfRange, "randomization/payload", "min <= max, min > -30 kg", "invalid");
  if (!(r.kp_min > 0 && r.kp_min <= r.kp_max && r.kd_min > 0 && r.kd_min <= r.kd_max))
    return make_error(ErrorCode::OutOfRange, "randomization/kp,kd", "0 < min <= max", "invalid");
  if (r.disturbance_interval < 0 || !(r.push_interval_seconds >= 0))
    return make_error(ErrorCode::OutOfRange, "randomization/intervals", ">= 0", "negative");
  return {};
}

/// Where and on what an episode starts.
struct EpisodeSpec {
  double x = 0, y = 0, yaw = 0;
  TerrainType terrain = TerrainType::Flat;
  Index level = 0;
  double difficulty = 0;
};

/// The base's tilt as the termination reads it: the larger of |pitch| and |roll| (rad) from the
/// gravity direction in the base frame.
inline double base_tilt(const Eigen::Vector3d& projected_gravity) {
  const double pitch = std::asin(std::clamp(projected_gravity.x(), -1.0, 1.0));
  const double roll = std::asin(std::clamp(-projected_gravity.y(), -1.0, 1.0));
  return std::max(std::abs(pitch), std::abs(roll));
}

/// Why an episode ended.
enum class EpisodeEnd { None, IllegalContact, Tilt, FellIntoGap, TimeOut };

inline const char* to_string(EpisodeEnd e) noexcept {
  switch (e) {
    case EpisodeEnd::None: return "none";
    case EpisodeEnd::IllegalContact: return "illegal_contact";
    case EpisodeEnd::Tilt: return "tilt";
    case EpisodeEnd::FellIntoGap: return "fell_into_gap";
    case EpisodeEnd::TimeOut: return "time_out";
  }
  return "?";
}

/// What one policy step gave.
struct StepOutcome {
  double reward = 0;
  bool terminated = false;  ///< a terminal state (no bootstrap)
  bool truncated = false;   ///< cut short by the time limit (bootstrap)
  EpisodeEnd end = EpisodeEnd::None;
};

/// The task for one robot on one adapter `A`.
template <class A>
class LocomotionTask {
  static_assert(check_simulator_adapter<A>(), "LocomotionTask needs a simulator adapter");

 public:
  LocomotionTask(TaskConfig c, RobotDescription robot) : c_(std::move(c)), r_(std::move(robot)) {
    CMOE_ASSERT(validate(c_).ok() && validate(r_).ok(), "LocomotionTask: invalid config (check validate())");
    layout_ = make_observation_layout(c_.obs);
    const Index n = r_.n_joints();
    st_ = RobotState::zeros(n, static_cast<Index>(r_.feet.size()), 4);
    frame_ = Vector<double>::Zero(layout_.frame_size);
    history_ = Vector<float>::Zero(layout_.history_size);
    heights_ = Vector<float>::Zero(layout_.n_heights);
    clean_heights_ = Vector<float>::Zero(layout_.n_heights);
    lag_ = std::vector<Vector<float>>(static_cast<std::size_t>(std::max<Index>(1, c_.height_noise.delay_frames + 1)),
                                      Vector<float>::Zero(layout_.n_heights));
    a_q_ = Vector<double>::Zero(n);
    reset_q_ = Vector<double>::Zero(n);
    reset_spec_.q = Vector<double>::Zero(n);
    a_qd_ = Vector<double>::Zero(n);
    a_tau_ = Vector<double>::Zero(n);
    cmd_ = JointCommand::zeros(n);
    prev_targets_ = Vector<double>::Zero(n);
    targets_ = Vector<double>::Zero(n);
    kp_scale_ = kd_scale_ = 1.0;
    reward_joints_ = reward_joint_sets(r_);
    for (Index i = 0; i < n; ++i) targets_(i) = prev_targets_(i) = r_.joints[static_cast<std::size_t>(i)].default_position;
  }

  /// Maps the adapter's joints to the description's by name; call once per adapter.
  Status bind(const A& adapter) {
    Result<JointRemap> m = make_joint_remap(adapter.joint_names(), r_.joint_names());
    if (!m) return m.status();
    remap_ = std::move(m).value();
    bound_ = true;
    return {};
  }
  bool bound() const noexcept { return bound_; }

  const TaskConfig& config() const noexcept { return c_; }
  const RobotDescription& robot() const noexcept { return r_; }
  const ObservationLayout& layout() const noexcept { return layout_; }
  const RobotState& state() const noexcept { return st_; }
  /// The episode's action delay: the physics steps of each policy step for which the previous
  /// action's targets still hold.
  Index action_delay() const noexcept { return delay_; }
  /// This episode's PD gain factors (kp, kd): 1 without randomisation.
  Eigen::Vector2d gain_scales() const noexcept { return {kp_scale_, kd_scale_}; }
  const RewardBreakdown& last_reward() const noexcept { return reward_; }
  const EpisodeSpec& episode() const noexcept { return ep_; }
  double episode_time() const noexcept { return static_cast<double>(steps_) * r_.policy_dt(); }
  Index episode_steps() const noexcept { return steps_; }
  /// Distance from the start in the xy plane (m).
  double distance() const noexcept {
    return std::hypot(st_.base_position.x() - start_x_, st_.base_position.y() - start_y_);
  }
  /// Forward progress along the start heading (m).
  double progress() const noexcept {
    return std::cos(ep_.yaw) * (st_.base_position.x() - start_x_) + std::sin(ep_.yaw) * (st_.base_position.y() - start_y_);
  }
  /// The disturbance force acting now (world, N).
  const Eigen::Vector3d& disturbance() const noexcept { return disturbance_; }

  /// Starts an episode: resets the adapter at the spec's pose, draws the episode's noise,
  /// randomisation and command, and fills the history with the first frame.
  void reset(A& adapter, const EpisodeSpec& spec, Rng& rng) {
    CMOE_ASSERT(bound_, "LocomotionTask::reset: bind() the adapter first");
    ep_ = spec;
    steps_ = 0;
    const Index n = r_.n_joints();
    ResetSpec& rs = reset_spec_;  // (members: an auto-reset allocates nothing)
    rs.x = spec.x;
    rs.y = spec.y;
    rs.yaw = spec.yaw;
    Vector<double>& q = reset_q_;
    for (Index i = 0; i < n; ++i) {
      const JointSpec& j = r_.joints[static_cast<std::size_t>(i)];
      double s = 1.0;
      if (c_.randomization.enabled) s = rng.uniform(c_.randomization.initial_q_scale_min, c_.randomization.initial_q_scale_max);
      q(i) = std::clamp(j.default_position * s, j.lower, j.upper);
    }
    remap_.invert(q, rs.q);
    if constexpr (detail::has_set_payload<A>::value) {
      const double kg = c_.randomization.enabled ? rng.uniform(c_.randomization.payload_min, c_.randomization.payload_max) : 0.0;
      adapter.set_payload(kg);
      mass_estimate_ = r_.mass + kg;
    }
    adapter.reset(rs);
    kp_scale_ = kd_scale_ = 1.0;
    if (c_.randomization.enabled) {
      kp_scale_ = rng.uniform(c_.randomization.kp_min, c_.randomization.kp_max);
      kd_scale_ = rng.uniform(c_.randomization.kd_min, c_.randomization.kd_max);
    }
    delay_ = c_.action_delay_max > 0 ? static_cast<Index>(rng.uniform_int(static_cast<std::uint64_t>(c_.action_delay_max + 1))) : 0;
    map_noise_ = c_.height_noise_enabled ? draw_episode_map_noise(c_.height_noise, rng) : EpisodeMapNoise{};
    chamfer_ = c_.height_noise_enabled ? draw_chamfer_radius(c_.height_noise, c_.map.dx, rng) : 0;
    disturbance_.setZero();
    for (Index i = 0; i < n; ++i) targets_(i) = prev_targets_(i) = q(i);
    st_.action.setZero();
    st_.last_action.setZero();
    st_.last_last_action.setZero();
    observe_set_ = false;
    for (auto& f : st_.feet) {
      f.air_time = 0;
      f.contact = f.contact_filtered = f.first_contact = false;
    }
    last_contact_.assign(st_.feet.size(), false);
    read_state(adapter);
    start_x_ = st_.base_position.x();
    start_y_ = st_.base_position.y();
    spawn_ground_ = adapter.terrain_height(start_x_, start_y_);
    draw_command(rng);
    update_heading_command();
    st_.last_qd = st_.qd;
    sample_heights(adapter, rng, true);
    build_frame(rng);
    for (Index k = 0; k < c_.obs.history; ++k)
      history_.segment(k * layout_.frame_size, layout_.frame_size) = frame_.cast<float>();
  }

  /// For the next step only: its observation frame shows `action` (n_joints values, taken as
  /// step() takes them: non-finite as 0, clipped) as the action taken, while the step executes
  /// and rewards the one it is given. For imitation with a mixed action (f label + (1 - f) mu):
  /// the learner's history then holds its own actions, not the expert's share of them, so that
  /// it cannot learn to continue the expert's last actions (the copycat problem of cloning from
  /// observation histories). A reset() in between drops it.
  void set_observed_action(const ConstVectorRef<double>& action) {
    const Index n = r_.n_joints();
    if (observed_action_.size() != n) observed_action_ = Vector<double>::Zero(n);
    for (Index i = 0; i < n; ++i) observed_action_(i) = taken_action(action, i);
    observe_set_ = true;
  }

  /// One policy step with `action` (n_joints values, the description's order; non-finite
  /// values count as 0). Returns the reward and whether the episode ended.
  StepOutcome step(A& adapter, const ConstVectorRef<double>& action, Rng& rng) {
    return step_impl(adapter, action, rng, KeepCommand{});
  }

  /// One policy step whose joint commands come from `command(adapter, JointCommand& cmd)`,
  /// called before every physics step with the PD command the action would give (adapter
  /// order) for it to replace: a controller that runs at the physics rate (a scripted gait,
  /// a model-based controller). `action` is what observations and rewards record as the
  /// action; everything else (disturbances, rewards, terminations) is as in step().
  template <class CommandFn>
  StepOutcome step_with_commands(A& adapter, const ConstVectorRef<double>& action, CommandFn&& command, Rng& rng) {
    return step_impl(adapter, action, rng, command);
  }

 private:
  struct KeepCommand {  // step(): the PD command as the action gives it
    void operator()(const A&, JointCommand&) const noexcept {}
  };
  template <class CommandFn>
  StepOutcome step_impl(A& adapter, const ConstVectorRef<double>& action, Rng& rng, CommandFn&& command) {
    // without a controller of its own the command changes only where the delayed targets end
    constexpr bool keep = std::is_same_v<std::decay_t<CommandFn>, KeepCommand>;
    CMOE_ASSERT(bound_, "LocomotionTask::step: bind() the adapter first");
    const Index n = r_.n_joints();
    st_.last_last_action = st_.last_action;
    st_.last_action = st_.action;
    for (Index i = 0; i < n; ++i) st_.action(i) = taken_action(action, i);
    prev_targets_ = targets_;
    for (Index i = 0; i < n; ++i) {
      const JointSpec& j = r_.joints[static_cast<std::size_t>(i)];
      targets_(i) = j.default_position + r_.action_scale * st_.action(i);
    }
    // disturbances: a new random force every `disturbance_interval` policy steps; a push (a
    // velocity change) every push interval
    const RandomizationConfig& dr = c_.randomization;
    if (dr.enabled && dr.disturbance_interval > 0 && steps_ % dr.disturbance_interval == 0)
      disturbance_ = Eigen::Vector3d(rng.uniform(-dr.disturbance_force, dr.disturbance_force),
                                     rng.uniform(-dr.disturbance_force, dr.disturbance_force), 0.0);
    if (!dr.enabled) disturbance_.setZero();
    const Index push_every =
        dr.push_interval_seconds > 0 ? std::max<Index>(1, static_cast<Index>(std::lround(dr.push_interval_seconds / r_.policy_dt()))) : 0;
    const bool push = dr.enabled && push_every > 0 && steps_ > 0 && steps_ % push_every == 0;
    Eigen::Vector3d push_dv = Eigen::Vector3d::Zero();
    if (push) push_dv = Eigen::Vector3d(rng.uniform(-dr.push_velocity, dr.push_velocity), rng.uniform(-dr.push_velocity, dr.push_velocity), 0);
    const double pdt = adapter.physics_dt();
    for (Index k = 0; k < r_.decimation; ++k) {
      JointCommand& ac = adapter_command_;
      if (!keep || k == 0 || k == delay_) {
        const Vector<double>& t = k < delay_ ? prev_targets_ : targets_;
        for (Index i = 0; i < n; ++i) {
          const JointSpec& j = r_.joints[static_cast<std::size_t>(i)];
          cmd_.q(i) = t(i);
          cmd_.qd(i) = 0;
          cmd_.kp(i) = j.kp * kp_scale_;
          cmd_.kd(i) = j.kd * kd_scale_;
          cmd_.tau_ff(i) = 0;
        }
        if (ac.size() != n) ac = JointCommand::zeros(n);
        remap_.invert(cmd_.q, ac.q);
        remap_.invert(cmd_.qd, ac.qd);
        remap_.invert(cmd_.kp, ac.kp);
        remap_.invert(cmd_.kd, ac.kd);
        remap_.invert(cmd_.tau_ff, ac.tau_ff);
      }
      command(static_cast<const A&>(adapter), ac);
      adapter.set_joint_command(ac);
      Eigen::Vector3d f = disturbance_;
      if (push && k == 0) f += mass_estimate_ * push_dv / pdt;
      if (f.squaredNorm() > 0) adapter.apply_base_force(f);
      adapter.step();
    }
    ++steps_;
    st_.last_qd = st_.qd;
    read_state(adapter);
    // commands
    if (!c_.commands.fixed) {
      const Index every = std::max<Index>(1, static_cast<Index>(std::lround(c_.commands.resample_seconds / r_.policy_dt())));
      if (steps_ % every == 0) draw_command(rng);
    }
    update_heading_command();
    // rewards (the authors' air-time bookkeeping around them)
    feet_air_time_begin(st_, r_.policy_dt());
    reward_ = compute_reward(c_.rewards, st_, r_, &reward_joints_);
    feet_air_time_end(st_);
    StepOutcome out;
    out.reward = reward_.total;
    // terminations
    const Eigen::Vector3d& g = st_.projected_gravity;
    const bool upside_down = g.z() > 0;
    if (c_.termination.illegal_contact && st_.illegal_contacts > 0) out.end = EpisodeEnd::IllegalContact;
    else if (upside_down || base_tilt(g) > c_.termination.tilt_limit)
      out.end = EpisodeEnd::Tilt;
    else if ((ep_.terrain == TerrainType::Gap || ep_.terrain == TerrainType::Mix1) &&
             st_.base_position.z() < spawn_ground_ + c_.termination.gap_fall_height)
      out.end = EpisodeEnd::FellIntoGap;
    else if (!st_.base_position.allFinite())
      out.end = EpisodeEnd::Tilt;
    out.terminated = out.end != EpisodeEnd::None;
    if (!out.terminated && episode_time() >= c_.episode_seconds - 1e-9) {
      out.truncated = true;
      out.end = EpisodeEnd::TimeOut;
    }
    // observations after the step
    sample_heights(adapter, rng, false);
    build_frame(rng);
    const Index F = layout_.frame_size;
    for (Index k = c_.obs.history - 1; k > 0; --k) history_.segment(k * F, F) = history_.segment((k - 1) * F, F);
    history_.head(F) = frame_.cast<float>();
    return out;
  }

 public:
  /// The actor observation (527 by default): history, then heights x height_scale.
  void actor_observation(VectorRef<float> out) const {
    CMOE_ASSERT(out.size() == layout_.actor_size, "actor_observation: size");
    out.head(layout_.history_size) = history_;
    out.segment(layout_.heights_offset, layout_.n_heights) = heights_ * static_cast<float>(c_.obs.height_scale);
  }
  /// The critic observation (128 by default): frame, base linear velocity x 2, disturbance force,
  /// clean heights x height_scale.
  void critic_observation(VectorRef<float> out) const {
    CMOE_ASSERT(out.size() == layout_.critic_size, "critic_observation: size");
    const Index F = layout_.frame_size;
    out.head(F) = frame_.cast<float>();
    out.segment(layout_.critic_velocity_offset, 3) = (st_.base_lin_vel * c_.obs.lin_vel_scale).cast<float>();
    if (c_.obs.critic_disturbance) out.segment(layout_.critic_velocity_offset + 3, 3) = disturbance_.cast<float>();
    out.segment(layout_.critic_heights_offset, layout_.n_heights) = clean_heights_ * static_cast<float>(c_.obs.height_scale);
  }
  /// Hints the cache to load the heap buffers a step reads and writes (the vectorised
  /// environment calls it for environment k + 1 while it steps k: each environment's state is
  /// evicted between two of its steps once there are more than a few dozen of them).
  void prefetch(const A& adapter) const noexcept {
    if constexpr (has_heightfield_terrain_v<A>) {
      if (const Heightfield* hf = adapter.terrain()) {
        // the square around the map's centre that holds the map at any yaw noise and offset
        const ElevationMapConfig& m = c_.map;
        const double hx = 0.5 * static_cast<double>(m.rows - 1) * m.dx, hy = 0.5 * static_cast<double>(m.cols - 1) * m.dy;
        const double cx = m.x_min + hx, cy = m.y_min + hy, cs = std::cos(st_.heading), sn = std::sin(st_.heading);
        detail::prefetch_region(*hf, st_.base_position.x() + cs * cx - sn * cy, st_.base_position.y() + sn * cx + cs * cy,
                                std::hypot(hx, hy) + 0.1);
      }
    }
    const auto v = [](const auto& x) { detail::prefetch_bytes(x.data(), sizeof(*x.data()) * static_cast<std::size_t>(x.size())); };
    v(history_), v(heights_), v(clean_heights_), v(fresh_), v(frame_), v(r_.joints);
    v(st_.q), v(st_.qd), v(st_.qdd), v(st_.tau), v(st_.last_qd), v(st_.action), v(st_.last_action),
        v(st_.last_last_action), v(st_.feet), v(st_.penalised_contact_forces);
    for (const FootState& f : st_.feet) v(f.sole_heights);
    v(a_q_), v(a_qd_), v(a_tau_), v(prev_targets_), v(targets_), v(penalised_);
    for (const JointCommand* c : {&cmd_, &adapter_command_}) v(c->q), v(c->qd), v(c->kp), v(c->kd), v(c->tau_ff);
  }
  /// The map the policy saw last (metres, before scaling) and the clean one.
  const Vector<float>& heights() const noexcept { return heights_; }
  const Vector<float>& clean_heights() const noexcept { return clean_heights_; }

  /// Sets the command (v_x, v_y, heading); used by benchmarks and tests.
  void set_command(double vx, double vy, double heading) {
    st_.command = Eigen::Vector3d(vx, vy, 0.0);
    st_.heading_command = heading;
    update_heading_command();
  }
  /// The payload the task assumes for pushes (kg); adapters that randomise mass set it.
  void set_mass_estimate(double kg) noexcept {
    if (std::isfinite(kg) && kg > 0) mass_estimate_ = kg;
  }

 private:
  void read_state(const A& adapter) {
    const BasePose bp = adapter.base_pose();
    const BaseTwist tw = adapter.base_twist();
    st_.base_position = bp.position;
    st_.base_quat_wxyz = bp.quat_wxyz;
    st_.base_lin_vel = tw.linear;
    st_.base_ang_vel = tw.angular;
    st_.projected_gravity = projected_gravity_wxyz(bp.quat_wxyz);
    st_.heading = yaw_wxyz(bp.quat_wxyz);
    adapter.joint_positions(a_q_);
    adapter.joint_velocities(a_qd_);
    adapter.joint_torques(a_tau_);
    remap_.apply(a_q_, st_.q);
    remap_.apply(a_qd_, st_.qd);
    remap_.apply(a_tau_, st_.tau);
    const Eigen::Matrix3d R = rotation_wxyz(bp.quat_wxyz);
    const Index nf = std::min<Index>(adapter.n_feet(), static_cast<Index>(st_.feet.size()));
    for (Index k = 0; k < nf; ++k) {
      const FootContact fc = adapter.foot(k);
      FootState& f = st_.feet[static_cast<std::size_t>(k)];
      f.position = fc.position;
      f.velocity = fc.velocity;
      f.contact_force = fc.contact_force;
      f.position_base = R.transpose() * (fc.position - bp.position);
      const bool c = fc.contact_force.norm() > 2.0 || fc.contact;  // the authors' 2 N
      f.contact_filtered = c || last_contact_[static_cast<std::size_t>(k)];
      last_contact_[static_cast<std::size_t>(k)] = c;
      f.contact = c;
      f.sole_heights.resize(4);
      for (std::size_t s = 0; s < 4; ++s)
        f.sole_heights[s] = fc.sole_points[s].z() - adapter.terrain_height(fc.sole_points[s].x(), fc.sole_points[s].y());
      // at an edge: a jump of more than 0.1 m within a cell of the foot
      const double h0 = adapter.terrain_height(fc.position.x(), fc.position.y());
      bool edge = false;
      for (const auto& d : {Eigen::Vector2d(0.05, 0), Eigen::Vector2d(-0.05, 0), Eigen::Vector2d(0, 0.05), Eigen::Vector2d(0, -0.05)})
        edge = edge || std::abs(adapter.terrain_height(fc.position.x() + d.x(), fc.position.y() + d.y()) - h0) > 0.1;
      f.at_edge = edge;
    }
    adapter.penalised_contacts(penalised_);
    st_.penalised_contact_forces = penalised_;
    st_.illegal_contacts = adapter.illegal_contacts();
    st_.terrain_type = static_cast<int>(ep_.terrain);
    st_.terrain_level = ep_.level;
  }

  void draw_command(Rng& rng) {
    const CommandConfig& k = c_.commands;
    double vx, vy, heading;
    if (k.fixed) {
      vx = k.fixed_vx;
      vy = k.fixed_vy;
      heading = k.fixed_heading;
    } else if (rng.uniform() < k.easy_fraction) {
      vx = rng.uniform(k.easy_vx_min, k.easy_vx_max);
      vy = rng.uniform(-k.easy_vy, k.easy_vy);
      heading = rng.uniform(-k.easy_heading, k.easy_heading);
    } else {
      vx = rng.uniform(k.hard_vx_min, k.hard_vx_max);
      vy = 0;
      heading = 0;
    }
    if (std::hypot(vx, vy) < k.zero_below) vx = vy = 0;
    st_.command = Eigen::Vector3d(vx, vy, 0.0);
    st_.heading_command = heading + ep_.yaw;
  }
  void update_heading_command() {
    const double e = wrap_to_pi(st_.heading_command - st_.heading);
    st_.command.z() = std::clamp(c_.commands.heading_gain * e, -c_.commands.yaw_rate_limit, c_.commands.yaw_rate_limit);
  }

  void sample_heights(const A& adapter, Rng& rng, bool reset) {
    MapPose p;
    p.x = st_.base_position.x();
    p.y = st_.base_position.y();
    p.z = st_.base_position.z();
    p.yaw = st_.heading;
    // the clean map (critic): the robot's yaw, no offsets
    const ElevationMapConfig& m = c_.map;
    ElevationMapConfig clean_cfg = m;
    clean_cfg.yaw = YawAlignment::RobotYawPlusNoise;
    fill_map(adapter, clean_cfg, p, clean_heights_);
    if (!c_.height_noise_enabled) {
      heights_ = clean_heights_;
      return;
    }
    p.yaw_noise = map_noise_.yaw;
    p.offset_x = map_noise_.offset_x;
    p.offset_y = map_noise_.offset_y;
    fill_map(adapter, m, p, fresh_);
    const double d = ep_.difficulty;
    if (chamfer_ > 0) chamfer_edges(fresh_, m.rows, m.cols, chamfer_, c_.height_noise.chamfer_jump);
    apply_salt_pepper(fresh_, m.rows, m.cols, c_.height_noise, d, rng);
    apply_additive_noise(fresh_, c_.height_noise, d, rng);
    // delay: a fixed lag of k frames, or (k = 0) the map kept with probability q
    const Index k = c_.height_noise.delay_frames;
    if (k > 0) {
      const std::size_t L = lag_.size();
      if (reset) {
        for (auto& v : lag_) v = fresh_;
        lag_head_ = 0;
      } else {
        lag_head_ = (lag_head_ + 1) % L;
        lag_[lag_head_] = fresh_;
      }
      heights_ = lag_[(lag_head_ + 1) % L];
    } else if (reset || !(rng.uniform() < c_.height_noise.delay_probability * c_.height_noise.intensity(d))) {
      heights_ = fresh_;
    }
  }
  void fill_map(const A& adapter, const ElevationMapConfig& m, const MapPose& p, Vector<float>& out) const {
    out.resize(m.size());
    if constexpr (has_heightfield_terrain_v<A>) {
      // the heightfield terrain_height reads (bilinearly): stepped along the map, a third of
      // the per-point cost
      if (const Heightfield* hf = adapter.terrain()) {
        sample_elevation_map_bilinear(*hf, m, p, out);
        return;
      }
    }
    sample_elevation_map_with([&](double x, double y) { return adapter.terrain_height(x, y); }, m, p, out);
  }

  // action entry i as a step takes it: missing or non-finite as 0, clipped to the action clip
  double taken_action(const ConstVectorRef<double>& action, Index i) const noexcept {
    const double a = i < action.size() && std::isfinite(action(i)) ? action(i) : 0.0;
    return std::clamp(a, -r_.action_clip, r_.action_clip);
  }

  void build_frame(Rng& rng) {
    const ObservationConfig& o = c_.obs;
    const ObservationNoiseConfig& nz = c_.obs_noise;
    const Index n = r_.n_joints();
    auto noise = [&](double scale) { return nz.enabled ? rng.uniform(-1.0, 1.0) * scale : 0.0; };
    Index at = 0;
    frame_(at++) = st_.command.x() * o.command_lin_vel_scale;
    frame_(at++) = st_.command.y() * o.command_lin_vel_scale;
    frame_(at++) = st_.command.z() * o.command_yaw_rate_scale;
    for (int i = 0; i < 3; ++i) frame_(at++) = (st_.base_ang_vel(i) + noise(nz.ang_vel)) * o.ang_vel_scale;
    for (int i = 0; i < 3; ++i) frame_(at++) = (st_.projected_gravity(i) + noise(nz.gravity)) * o.gravity_scale;
    for (Index i = 0; i < n; ++i)
      frame_(at++) = (st_.q(i) - r_.joints[static_cast<std::size_t>(i)].default_position + noise(nz.dof_pos)) * o.dof_pos_scale;
    for (Index i = 0; i < n; ++i) frame_(at++) = (st_.qd(i) + noise(nz.dof_vel)) * o.dof_vel_scale;
    const Vector<double>& shown = observe_set_ ? observed_action_ : st_.action;  // set_observed_action()
    observe_set_ = false;
    for (Index i = 0; i < n; ++i) frame_(at++) = shown(i) * o.action_scale;
    for (Index i = 0; i < frame_.size(); ++i)
      if (!std::isfinite(frame_(i))) frame_(i) = 0;  // a simulator's NaN never reaches the policy
    CMOE_ASSERT(at == layout_.frame_size, "build_frame: layout");
  }

  TaskConfig c_;
  RobotDescription r_;
  ObservationLayout layout_;
  JointRemap remap_;
  bool bound_ = false;
  RobotState st_;
  RewardBreakdown reward_;
  RewardJointSets reward_joints_;
  EpisodeSpec ep_;
  Index steps_ = 0;
  double start_x_ = 0, start_y_ = 0, spawn_ground_ = 0, mass_estimate_ = 32.1;
  double kp_scale_ = 1, kd_scale_ = 1;
  Index delay_ = 0, chamfer_ = 0;
  EpisodeMapNoise map_noise_;
  Eigen::Vector3d disturbance_ = Eigen::Vector3d::Zero();
  Vector<double> frame_;
  Vector<double> observed_action_;  ///< set_observed_action(): the next frame's action
  bool observe_set_ = false;
  Vector<float> history_, heights_, clean_heights_, fresh_;
  std::vector<Vector<float>> lag_;
  std::size_t lag_head_ = 0;
  Vector<double> a_q_, a_qd_, a_tau_, prev_targets_, targets_, reset_q_;
  ResetSpec reset_spec_;
  JointCommand cmd_, adapter_command_;
  std::vector<bool> last_contact_;
  std::vector<double> penalised_;
};

}  // namespace cmoe
