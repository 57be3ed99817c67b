// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// N locomotion tasks as one `VecEnv` (rl/env.hpp) for PPO: a terrain curriculum grid shared by
/// all environments, auto-reset with the observations after the reset (and the critic
/// observation the step reached before it in `next_critic_obs`), terminated and truncated kept
/// apart, and optional threads.
///
/// Each environment has its own random stream, seeded from the environment's seed and index,
/// so results do not depend on the number of threads. At each episode's end the environment's
/// terrain level moves by the curriculum rule (terrain/curriculum.hpp) and it restarts on its
/// tile's start platform.
///
/// With `expert` (adapters that are gait models and copyable: the kinematic harness), every
/// environment also runs a `GaitExpert` (sim/gait_expert.hpp) that follows its episodes, and
/// expert_actions() gives its labels at the current states for imitation (each moved towards
/// its task's executed action by GaitExpertConfig::label_smoothing).

#include "cmoe/core/rng.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/rl/env.hpp"
#include "cmoe/sim/gait_expert.hpp"
#include "cmoe/sim/kinematic_harness.hpp"
#include "cmoe/sim/locomotion_task.hpp"
#include "cmoe/terrain/curriculum.hpp"

#include <functional>  // function
#include <type_traits>  // is_same_v
#include <memory>      // shared_ptr, make_shared
#include <string>      // to_string
#include <thread>      // thread
#include <vector>      // vector

namespace cmoe {

struct SimVecEnvConfig {
  Index n_envs = 64;
  Index threads = 1;              ///< worker threads per step (1: the calling thread)
  std::uint64_t seed = 1;
  TaskConfig task;
  CurriculumConfig curriculum;
  TerrainTileConfig tile;         ///< one curriculum tile
  bool curriculum_enabled = true;
  double spawn_noise = 0.5;       ///< xy noise on the start position (m), within the platform
  double yaw_noise = 0.0;         ///< U(+-this) start yaw (rad)
  bool expert = false;            ///< a GaitExpert per environment (see the file comment)
  GaitExpertConfig expert_config;  ///< with `expert`
};

inline Status validate(const SimVecEnvConfig& c) {
  if (c.n_envs < 1 || c.n_envs > (Index(1) << 20))
    return make_error(ErrorCode::OutOfRange, "n_envs", "in [1, 2^20]", std::to_string(c.n_envs));
  if (c.threads < 1 || c.threads > 256)
    return make_error(ErrorCode::OutOfRange, "threads", "in [1, 256]", std::to_string(c.threads));
  if (Status s = validate(c.task); !s) return s;
  if (Status s = validate(c.curriculum); !s) return s;
  if (Status s = validate(c.tile); !s) return s;
  if (!(c.spawn_noise >= 0 && c.spawn_noise <= c.tile.start_platform))
    return make_error(ErrorCode::OutOfRange, "spawn_noise", "in [0, start_platform]", std::to_string(c.spawn_noise));
  if (c.expert) return validate(c.expert_config);
  return {};
}

namespace detail {
struct NoExpert {};
}  // namespace detail

/// The vectorised locomotion environment on adapter `A` (the kinematic harness by default).
/// `make_adapter(terrain)` builds one adapter on the shared terrain. `expert` needs an adapter
/// that is a gait model, copyable and default-constructible (asserted).
template <class S, class A = KinematicHarness>
class SimVecEnv final : public VecEnv<S> {
  static constexpr bool kExpertCapable =
      is_gait_model_v<A> && std::is_copy_constructible_v<A> && std::is_default_constructible_v<A>;
  using Expert = std::conditional_t<kExpertCapable, GaitExpert<A>, detail::NoExpert>;

 public:
  using AdapterFactory = std::function<A(std::shared_ptr<const Heightfield>)>;

  SimVecEnv(SimVecEnvConfig c, RobotDescription robot, AdapterFactory make_adapter)
      : c_(std::move(c)), robot_(std::move(robot)) {
    CMOE_ASSERT(validate(c_).ok(), "SimVecEnv: invalid config (check validate())");
    CMOE_ASSERT(!c_.expert || kExpertCapable, "SimVecEnv: an expert needs a copyable gait-model adapter");
    Rng terrain_rng(c_.seed ^ 0x7e22a1full);
    grid_ = std::make_shared<CurriculumGrid>(make_curriculum_grid(c_.curriculum, c_.tile, terrain_rng));
    terrain_ = std::shared_ptr<const Heightfield>(grid_, &grid_->field);
    const std::size_t n = static_cast<std::size_t>(c_.n_envs);
    adapters_.reserve(n);
    tasks_.reserve(n);
    for (std::size_t e = 0; e < n; ++e) {
      adapters_.push_back(make_adapter(terrain_));
      tasks_.emplace_back(c_.task, robot_);
      const Status s = tasks_.back().bind(adapters_.back());
      CMOE_ASSERT(s.ok(), "SimVecEnv: the adapter's joints do not match the robot description");
      rngs_.emplace_back(c_.seed * 0x9e3779b97f4a7c15ull + e + 1);
    }
    if constexpr (kExpertCapable) {
      if (c_.expert) experts_.assign(n, Expert(c_.expert_config));
    }
    levels_.assign(n, 0);
    columns_.assign(n, 0);
    const Index n_types = static_cast<Index>(c_.curriculum.types.size());
    for (std::size_t e = 0; e < n; ++e) {
      columns_[e] = static_cast<Index>(e) % n_types;
      levels_[e] = c_.curriculum_enabled
                       ? static_cast<Index>(rngs_[e].uniform_int(static_cast<std::uint64_t>(std::min(c_.curriculum.max_init_level, c_.curriculum.n_levels - 1) + 1)))
                       : c_.curriculum.n_levels - 1;
    }
    const Index n_obs = tasks_.front().layout().actor_size, n_critic = tasks_.front().layout().critic_size;
    spec_ = EnvSpec{c_.n_envs, n_obs, n_critic, robot_.n_joints()};
    action_scratch_.assign(static_cast<std::size_t>(std::max<Index>(1, c_.threads)), Vector<double>(spec_.n_actions));
  }

  EnvSpec spec() const override { return spec_; }

  void reset(Rng& rng, EnvBuffers<S>& out) override {
    (void)rng;  // every environment draws from its own stream
    ensure(out);
    for (Index e = 0; e < c_.n_envs; ++e) {
      start_episode(e);
      write_obs(e, out);
      out.terminated[static_cast<std::size_t>(e)] = out.truncated[static_cast<std::size_t>(e)] = 0;
      out.reward(0, e) = 0;
    }
  }

  void step(const ConstMatrixRef<S>& actions, Rng& rng, EnvBuffers<S>& out) override {
    (void)rng;
    CMOE_ASSERT(actions.rows() == spec_.n_actions && actions.cols() == c_.n_envs, "SimVecEnv::step: actions shape");
    ensure(out);
    parallel([&](Index t, Index lo, Index hi) {
      Vector<double>& a = action_scratch_[static_cast<std::size_t>(t)];  // (one per thread)
      for (Index e = lo; e < hi; ++e) step_one(e, actions, a, out);
    });
    observe_next_ = false;
  }

  bool set_observed_actions(const ConstMatrixRef<S>& observed) override {
    if (observed.rows() != spec_.n_actions || observed.cols() != c_.n_envs) return false;
    observed_ = observed;
    observe_next_ = true;
    return true;
  }

  bool supports_observed_actions() const override { return true; }

  bool has_expert() const override { return !experts_.empty(); }

  bool expert_actions(MatrixRef<S> out) override {
    if (experts_.empty() || out.rows() != spec_.n_actions || out.cols() != c_.n_envs) return false;
    if constexpr (kExpertCapable) {
      parallel([&](Index t, Index lo, Index hi) {
        Vector<double>& a = action_scratch_[static_cast<std::size_t>(t)];
        for (Index e = lo; e < hi; ++e) {
          const std::size_t k = static_cast<std::size_t>(e);
          experts_[k].label(adapters_[k], robot_, a, &tasks_[k].state().action, tasks_[k].action_delay());
          out.col(e) = a.cast<S>();
        }
      });
    }
    return true;
  }

  // ---- inspection --------------------------------------------------------------------------
  const CurriculumGrid& grid() const noexcept { return *grid_; }
  const LocomotionTask<A>& task(Index e) const { return tasks_[static_cast<std::size_t>(e)]; }
  const A& adapter(Index e) const { return adapters_[static_cast<std::size_t>(e)]; }
  Index level(Index e) const { return levels_[static_cast<std::size_t>(e)]; }
  TerrainType terrain(Index e) const {
    return c_.curriculum.types[static_cast<std::size_t>(columns_[static_cast<std::size_t>(e)])];
  }
  /// Every environment's curriculum level, and their random streams (for checkpoints).
  const std::vector<Index>& levels() const noexcept { return levels_; }
  std::vector<Rng::State> rng_states() const {
    std::vector<Rng::State> s;
    for (const Rng& r : rngs_) s.push_back(r.state());
    return s;
  }
  /// Restores them (a resumed run: the next episodes start at these levels, on these
  /// streams). Errors: a count other than n_envs, a level outside [0, n_levels).
  Status restore(const std::vector<Index>& levels, const std::vector<Rng::State>& rngs) {
    if (static_cast<Index>(levels.size()) != c_.n_envs || static_cast<Index>(rngs.size()) != c_.n_envs)
      return make_error(ErrorCode::SizeMismatch, "levels/rngs", std::to_string(c_.n_envs) + " environments",
                        std::to_string(levels.size()) + " / " + std::to_string(rngs.size()));
    for (std::size_t e = 0; e < levels.size(); ++e)
      if (levels[e] < 0 || levels[e] >= c_.curriculum.n_levels)
        return make_error(ErrorCode::OutOfRange, "levels[" + std::to_string(e) + "]",
                          "in [0, " + std::to_string(c_.curriculum.n_levels) + ")", std::to_string(levels[e]));
    levels_ = levels;
    for (std::size_t e = 0; e < rngs.size(); ++e) rngs_[e].set_state(rngs[e]);
    return {};
  }
  /// Mean terrain level over the environments.
  double mean_level() const {
    double s = 0;
    for (Index l : levels_) s += static_cast<double>(l);
    return s / static_cast<double>(levels_.size());
  }

 private:
  void ensure(EnvBuffers<S>& out) const {
    if (out.actor_obs.rows() != spec_.n_actor_obs || out.actor_obs.cols() != spec_.n_envs) out = make_env_buffers<S>(spec_);
  }

  void start_episode(Index e) {
    const std::size_t k = static_cast<std::size_t>(e);
    Rng& r = rngs_[k];
    EpisodeSpec sp;
    grid_->origin(levels_[k], columns_[k], sp.x, sp.y);
    sp.x += r.uniform(-0.5, 0.5) * c_.spawn_noise;
    sp.y += r.uniform(-0.5, 0.5) * c_.spawn_noise;
    sp.yaw = c_.yaw_noise > 0 ? r.uniform(-c_.yaw_noise, c_.yaw_noise) : 0.0;
    sp.terrain = c_.curriculum.types[static_cast<std::size_t>(columns_[k])];
    sp.level = levels_[k];
    sp.difficulty = level_difficulty(levels_[k], c_.curriculum.n_levels);
    tasks_[k].reset(adapters_[k], sp, r);
    if constexpr (kExpertCapable) {
      if (!experts_.empty()) experts_[k].reset(adapters_[k]);
    }
  }

  // work(thread, lo, hi) over the environments, split in contiguous blocks over the threads
  template <class Work>
  void parallel(const Work& work) {
    const Index T = std::min(c_.threads, c_.n_envs);
    if (T <= 1) {
      work(Index(0), Index(0), c_.n_envs);
      return;
    }
    std::vector<std::thread> pool;
    const Index chunk = (c_.n_envs + T - 1) / T;
    for (Index t = 1; t < T; ++t) {
      const Index lo = t * chunk, hi = std::min(c_.n_envs, lo + chunk);
      if (lo < hi) pool.emplace_back(work, t, lo, hi);
    }
    work(Index(0), Index(0), std::min(c_.n_envs, chunk));
    for (auto& th : pool) th.join();
  }

  // (`critic_is_next`: the critic observation is the one just written to next_critic_obs)
  void write_obs(Index e, EnvBuffers<S>& out, bool critic_is_next = false) {
    const LocomotionTask<A>& t = tasks_[static_cast<std::size_t>(e)];
    if constexpr (std::is_same_v<S, float>) {
      t.actor_observation(out.actor_obs.col(e));
    } else {
      Vector<float>& a = scratch_actor();
      t.actor_observation(a);
      out.actor_obs.col(e) = a.cast<S>();
    }
    if (critic_is_next) {
      out.critic_obs.col(e) = out.next_critic_obs.col(e);
      return;
    }
    critic_into(t, out.critic_obs, e);
  }
  void critic_into(const LocomotionTask<A>& t, Matrix<S>& m, Index e) const {
    if constexpr (std::is_same_v<S, float>) {
      t.critic_observation(m.col(e));
    } else {
      Vector<float>& c = scratch_critic();
      t.critic_observation(c);
      m.col(e) = c.cast<S>();
    }
  }
  // per-thread scratch vectors (one per thread that touches them)
  Vector<float>& scratch_actor() const {
    thread_local Vector<float> v;
    if (v.size() != spec_.n_actor_obs) v.resize(spec_.n_actor_obs);
    return v;
  }
  Vector<float>& scratch_critic() const {
    thread_local Vector<float> v;
    if (v.size() != spec_.n_critic_obs) v.resize(spec_.n_critic_obs);
    return v;
  }

  void step_one(Index e, const ConstMatrixRef<S>& actions, Vector<double>& a, EnvBuffers<S>& out) {
    const std::size_t k = static_cast<std::size_t>(e);
    // two stages: the objects of environment k + 2 (so that reading their buffer pointers next
    // time does not stall), the heap buffers and output columns of k + 1
    if (e + 2 < c_.n_envs) {
      detail::prefetch_bytes(&adapters_[k + 2], sizeof(A));
      detail::prefetch_bytes(&tasks_[k + 2], sizeof(LocomotionTask<A>));
    }
    if (e + 1 < c_.n_envs) {
      tasks_[k + 1].prefetch(adapters_[k + 1]);
      for (const Matrix<S>* m : {&out.actor_obs, &out.critic_obs, &out.next_critic_obs})
        detail::prefetch_bytes(&(*m)(0, e + 1), sizeof(S) * static_cast<std::size_t>(m->rows()));
    }
    LocomotionTask<A>& t = tasks_[k];
    if (observe_next_) {  // set_observed_actions(): the frame shows these instead
      for (Index i = 0; i < spec_.n_actions; ++i) a(i) = static_cast<double>(observed_(i, e));
      t.set_observed_action(a);
    }
    for (Index i = 0; i < spec_.n_actions; ++i) a(i) = static_cast<double>(actions(i, e));
    StepOutcome o;
    if constexpr (kExpertCapable) {
      if (!experts_.empty()) {
        Expert& x = experts_[k];  // follows the episode whoever drives it
        o = t.step_with_commands(adapters_[k], a, [&x](const A& h, JointCommand&) { x.observe(h); }, rngs_[k]);
      } else {
        o = t.step(adapters_[k], a, rngs_[k]);
      }
    } else {
      o = t.step(adapters_[k], a, rngs_[k]);
    }
    out.reward(0, e) = static_cast<S>(o.reward);
    out.terminated[k] = o.terminated ? 1 : 0;
    out.truncated[k] = o.truncated ? 1 : 0;
    critic_into(t, out.next_critic_obs, e);
    const bool ended = o.terminated || o.truncated;
    if (ended) {
      if (c_.curriculum_enabled)
        levels_[k] = next_terrain_level(levels_[k], t.progress(), t.state().command.x(), c_.curriculum, rngs_[k]);
      start_episode(e);
    }
    write_obs(e, out, !ended);  // no reset: the next critic observation is the critic's
  }

  SimVecEnvConfig c_;
  RobotDescription robot_;
  std::shared_ptr<CurriculumGrid> grid_;
  std::shared_ptr<const Heightfield> terrain_;
  std::vector<A> adapters_;
  std::vector<LocomotionTask<A>> tasks_;
  std::vector<Rng> rngs_;
  std::vector<Expert> experts_;  ///< empty without `expert`
  std::vector<Vector<double>> action_scratch_;  ///< the actions of one environment, per thread
  std::vector<Index> levels_, columns_;
  Matrix<S> observed_;        ///< set_observed_actions(): what the next step's frames show
  bool observe_next_ = false;
  EnvSpec spec_;
};

/// A SimVecEnv on the kinematic harness, configs checked.
template <class S>
Result<std::unique_ptr<SimVecEnv<S>>> make_harness_vec_env(const SimVecEnvConfig& c, const HarnessConfig& h = {}) {
  if (Status s = validate(c); !s) return s.error();
  if (Status s = validate(h); !s) return s.error();
  auto factory = [h](std::shared_ptr<const Heightfield> terrain) {
    KinematicHarness k(h);
    k.set_validated_terrain(std::move(terrain));  // generated by the environment itself
    return k;
  };
  return std::unique_ptr<SimVecEnv<S>>(new SimVecEnv<S>(c, h.robot, factory));
}

}  // namespace cmoe
