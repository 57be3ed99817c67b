// SPDX-License-Identifier: BSD-3-Clause
// The scripted gait as an imitation teacher: its label is the held target whose PD torque
// averages the gait's torques over the step (checked against the gait's own commands, run
// independently), its labels walk the task that a standing robot does not, it starts its gait
// again where the robot left the plan, and an environment's expert follows the episode without
// changing it.

#include "cmoe/rl/runner.hpp"
#include "cmoe/sim/gait_expert.hpp"
#include "cmoe/sim/kinematic_harness.hpp"
#include "cmoe/sim/locomotion_task.hpp"
#include "cmoe/sim/vec_env.hpp"
#include "../support/quiet_task.hpp"

#include <doctest/doctest.h>

#include <cmath>

using namespace cmoe;

namespace {

struct Episode {
  KinematicHarness sim;
  LocomotionTask<KinematicHarness> task{test::quiet_task_config(), g1_description()};
  Rng rng{4};
  Episode() {
    REQUIRE(task.bind(sim).ok());
    EpisodeSpec sp;
    sp.x = 1.0;
    sp.y = 1.5;
    task.reset(sim, sp, rng);
  }
};

// `steps` policy steps driven by `act(sim, action)`, the expert observing: the forward distance
double drive(Episode& e, GaitExpert<KinematicHarness>& x, int steps, bool labels) {
  const double x0 = e.sim.base_pose().position.x();
  Vector<double> a = Vector<double>::Zero(12);
  for (int t = 0; t < steps; ++t) {
    if (labels) x.label(e.sim, g1_description(), a);
    const StepOutcome o =
        e.task.step_with_commands(e.sim, a, [&x](const KinematicHarness& h, JointCommand&) { x.observe(h); }, e.rng);
    if (o.terminated || o.truncated) break;
  }
  return e.sim.base_pose().position.x() - x0;
}

}  // namespace

TEST_CASE("the expert's label: the held PD target that averages the gait's torques over the step") {
  Episode e;
  const RobotDescription robot = g1_description();
  GaitExpert<KinematicHarness> x;
  x.reset(e.sim);
  (void)drive(e, x, 40, true);  // somewhere in the walk
  Vector<double> a(12);
  x.label(e.sim, robot, a);
  CHECK(a.allFinite());
  CHECK(a.cwiseAbs().maxCoeff() > 0.05);
  // the gait's own next step, run independently on copies
  KinematicHarness h = e.sim;
  ScriptedGait g = x.gait();
  JointCommand c = JointCommand::zeros(12);
  Eigen::Matrix<double, 12, 1> q, qd, tau_gait = Eigen::Matrix<double, 12, 1>::Zero(), tau_pd = tau_gait;
  for (Index k = 0; k < robot.decimation; ++k) {
    g.command(h, c);
    h.joint_positions(q);
    h.joint_velocities(qd);
    for (Index i = 0; i < 12; ++i) {
      const JointSpec& j = robot.joints[static_cast<std::size_t>(i)];
      CHECK(c.kp(i) == 0.0);  // the gait commands torques
      tau_gait(i) += c.tau_ff(i);
      const double target = j.default_position + robot.action_scale * a(i);
      tau_pd(i) += j.kp * (target - q(i)) - j.kd * qd(i);
    }
    h.set_joint_command(c);
    h.step();
  }
  for (Index i = 0; i < 12; ++i) {
    INFO("joint " << i);
    CHECK(tau_pd(i) == doctest::Approx(tau_gait(i)).epsilon(1e-9).scale(1.0));
  }
  // a label leaves the simulator and the expert's own gait where they were
  const Eigen::Vector3d p = e.sim.base_pose().position;
  Vector<double> again(12);
  x.label(e.sim, robot, again);
  CHECK(again == a);
  CHECK(e.sim.base_pose().position == p);
}

TEST_CASE("the expert's labels walk the task, the zero action stands") {
  Episode walked, stood;
  GaitExpert<KinematicHarness> x1, x2;
  x1.reset(walked.sim);
  x2.reset(stood.sim);
  const double d_walk = drive(walked, x1, 250, true);   // 5 s
  const double d_stand = drive(stood, x2, 250, false);
  MESSAGE("5 s: labels " << d_walk << " m, zero action " << d_stand << " m; the standing robot's expert started again "
                         << x2.replans() << " times");
  CHECK(d_walk > 1.5);
  CHECK(std::abs(d_stand) < 0.3);
  // the plan walks on while the robot stands: the expert starts the gait again from the state
  CHECK(x2.replans() >= 3);
  CHECK(x1.replans() < x2.replans());
}

TEST_CASE("an environment's expert follows it without changing it, and labels its states") {
  SimVecEnvConfig c;
  c.n_envs = 4;
  c.seed = 5;
  c.curriculum.n_levels = 3;
  c.tile.length = 4;
  c.tile.width = 4;
  c.tile.start_platform = 1.0;
  c.spawn_noise = 0.4;
  c.task.episode_seconds = 0.5;  // restarts within the run
  SimVecEnvConfig cx = c;
  cx.expert = true;
  auto plain = make_harness_vec_env<float>(c);
  auto taught = make_harness_vec_env<float>(cx);
  REQUIRE(plain.ok());
  REQUIRE(taught.ok());
  CHECK_FALSE(plain.value()->has_expert());
  CHECK(taught.value()->has_expert());
  Rng r1(1), r2(1);
  EnvBuffers<float> b1, b2;
  plain.value()->reset(r1, b1);
  taught.value()->reset(r2, b2);
  Matrix<float> labels(12, 4), a(12, 4);
  CHECK_FALSE(plain.value()->expert_actions(labels));
  Matrix<float> wrong(12, 3);
  CHECK_FALSE(taught.value()->expert_actions(wrong));
  Rng noise(9);
  for (int t = 0; t < 40; ++t) {
    REQUIRE(taught.value()->expert_actions(labels));
    CHECK(labels.allFinite());
    for (Index e = 0; e < 4; ++e)
      for (Index i = 0; i < 12; ++i) a(i, e) = static_cast<float>(0.3 * noise.normal());
    plain.value()->step(a, r1, b1);
    taught.value()->step(a, r2, b2);
  }
  CHECK(b1.actor_obs == b2.actor_obs);
  CHECK(b1.reward == b2.reward);
  // imitation needs the expert
  Rng rng(3);
  ActorCritic<float> model = make_actor_critic<float>(official_config(PolicyVariant::Base), rng);
  PpoConfig pc = official_ppo_config();
  pc.n_steps = 2;
  pc.imitation_coef = 1.0;
  CHECK_FALSE(make_on_policy_runner(model, *plain.value(), pc).ok());
  auto runner = make_on_policy_runner(model, *taught.value(), pc);
  REQUIRE(runner.ok());
  CHECK(runner.value().set_expert_share(0.5).ok());
  const IterationStats it = runner.value().iterate(rng);
  CHECK(it.update.status.ok());
  CHECK(it.update.imitation_loss > 0);
  const RolloutStorage<float>& st = runner.value().storage();
  REQUIRE(st.expert_actions.cols() == st.size());
  CHECK(st.expert_actions.allFinite());
}

TEST_CASE("expert configs out of range are refused") {
  SimVecEnvConfig c;
  c.expert = true;
  c.expert_gait.speed = -1;
  CHECK_FALSE(make_harness_vec_env<float>(c).ok());
}
