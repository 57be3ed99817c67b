// SPDX-License-Identifier: BSD-3-Clause
// cmoe_reward_probe: what the training task's reward pays for, controller by controller, on
// the kinematic harness with the training task's commands, noise and randomisation:
//   zero         the default pose held (action 0)
//   noise        Gaussian actions of --std (what an untrained policy's exploration does)
//   aware        the terrain-aware scripted gait at the physics rate
//   aware_pd     the same gait's commands as a policy could give them: at each policy step the
//                action whose joint targets give, with the nominal PD gains and no feed-forward
//                torque, the torque the gait asks for then (held for the policy step, through
//                the task's action delay and gain factors like any action)
//   expert       the gait's labels for imitation as actions (sim/gait_expert.hpp: the held
//                target whose PD torque averages the gait's along a look-ahead of the step)
//   expert_noise the labels plus Gaussian noise of --std (what imitation's expert-driven
//                environments do with a policy of that std)
//   policy       with --policy MODEL: the model's action mean, mixed with the labels by
//                --policy-mix F (F label + (1 - F) mean; 0 by default: the model drives), the
//                expert labelling the states it visits (DAgger's rollout); its row also gives
//                mse(mean, label) over the steps
// Per controller: the mean episode length, the reward per step, the worst single step, the
// forward speed and how many episodes ended in a fall (by a body contact, a tilt, a fall into a
// gap; the rest ran to the time limit), then each reward term's mean per step.
// --start-pose nominal starts the episodes from the default joint angles instead of the
// authors' q0 x U(0.5, 1.5) (cmoe_train's flag of the same name).
//
//   cmoe_reward_probe [--episodes N] [--steps T] [--std S] [--seed S] [--terrain flat|...]
//                     [--difficulty D] [--disturbances on|off] [--expert-replan restart|continue]
//                     [--expert-lift-wait F] [--expert-gait NAME=VALUE]... [--expert-smoothing S]
//                     [--dump-labels FILE] [--policy MODEL] [--policy-mix F]
//                     [--expert-kind scripted|reactive] [--expert-label torque|targets|shooting]
//                     [--expert-label-bandwidth W] [--dump-noisy] [--start-pose randomised|nominal]
//                     [--obs-noise on|off] [--dump-hidden] [--noise-correlation R]
//
// --disturbances off leaves out the random forces on the base and the pushes, and
// --expert-replan sets how the expert takes up a plan the robot has left and --expert-lift-wait
// whether its swing waits for the robot's foot, --expert-gait sets a parameter of its gait and
// --expert-smoothing moves its labels towards the previous executed action (cmoe_train's flags
// of the same names; the `aware` and `aware_pd` rows run the gait with the same parameters);
// --expert-kind reactive makes the reactive gait (sim/reactive_gait.hpp) the expert and the
// gait of those rows. --expert-label targets labels with the gait's joint targets, their
// feed-forward and --expert-label-bandwidth W of feedback through the PD instead of its
// torques (GaitExpertConfig::label, sim/gait_expert.hpp); --expert-label shooting with the
// held target whose step ends where the gait's does; --expert-label-delay 1 works the label
// out after the task's action delay (GaitExpertConfig::label_after_delay).
// --dump-labels FILE writes the `expert` row's policy observations and labels, for
// tools/fit_labels.py: the 8 bytes "CMOELBL1", int32 observation size and action count, then
// per policy step float32 [actor observation, label, episode index]; with --policy, the
// `policy` row's instead (the states the model visits, labelled); with --dump-noisy, the
// `expert_noise` row's (the states of the labels with noise of std --std on them, labelled
// clean: demonstrations with noise injected, which reach states off the expert's own walk).
// --dump-hidden adds to every record, after the observation, the state the observation does
// not carry, 24 values: the feet's contacts (2), double support, the stance foot, the tipping
// displacement and its rate (world xy, 2 + 2), the zero-moment point's distance outside the
// support (world xy, 2), the base's linear velocity (base frame, 3), the mass with the
// payload, the episode's PD gain factors kp, kd (2), the double-support blend's weight, the
// feet's pin ages (s, at most 1; 2), the pinned soles' tilts (their normals' world x and y,
// zero where not pinned; 2 + 2) and the yaw from the expert's heading (rad; the expert walks
// along the heading it had at the episode's start, whatever the command). The header is then "CMOELBL2" and
// three int32 (observation size, action count, hidden count). --obs-noise off leaves out the
// observation noise (TaskConfig::obs_noise), to tell its part in what a policy cannot learn.
// --noise-correlation R in [0, 1) makes the `expert_noise` row's noise an AR(1) process per
// joint, n_t = R n_(t-1) + sqrt(1 - R^2) S e_t (e_t standard normal, n_0 = S e_0): the same
// standard deviation S (--std) at every step, drifting over about 1 / (1 - R) policy steps
// instead of changing at every step, as a learner's errors do. 0, the default, is white noise.

#include "cmoe/core/angle.hpp"
#include "cmoe/sim/benchmark.hpp"
#include "cmoe/sim/gait_expert.hpp"
#include "cmoe/sim/kinematic_harness.hpp"
#include "cmoe/sim/locomotion_task.hpp"
#include "cmoe/sim/reactive_gait.hpp"
#include "cmoe/sim/scripted_gait.hpp"
#include "cmoe/terrain/generators.hpp"
#include "tool_args.hpp"
#include "tool_bench_args.hpp"
#include "tool_harness_args.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>

namespace {

struct Probe {
  double steps = 0, episodes = 0, reward = 0, worst = 1e300, vx = 0;
  std::array<double, cmoe::kRewardTermCount> terms{};
  std::array<cmoe::Index, 3> falls{};  ///< episodes ended by a body contact, a tilt, a fall into a gap
};

int usage() {
  std::fprintf(stderr,
               "usage: cmoe_reward_probe [--episodes N] [--steps T] [--std S] [--seed S] [--terrain NAME] [--difficulty D]\n"
               "         [--disturbances on|off] [--expert-replan restart|continue] [--expert-lift-wait F]\n"
               "         [--expert-gait NAME=VALUE]... [--expert-smoothing S] [--dump-labels FILE]\n"
               "         [--policy MODEL] [--policy-mix F] [--expert-kind scripted|reactive]\n"
               "         [--expert-label torque|targets|shooting] [--expert-label-bandwidth W] [--dump-noisy]\n"
               "         [--expert-label-delay 0|1]\n"
               "         [--start-pose randomised|nominal] [--obs-noise on|off] [--dump-hidden]\n"
               "         [--noise-correlation R]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace cmoe;
  double episodes = 64, max_steps = 500, std_dev = 0.5, seed = 3, difficulty = 0.0, lift_wait = 0, policy_mix = 0,
         noise_rho = 0;
  ScriptedGaitConfig gait_config = terrain_aware_gait();
  std::string terrain_name = "flat", disturbances = "on", expert_replan = "restart", dump_path, policy_path, expert_kind = "scripted",
              start_pose = "randomised", obs_noise = "on";
  GaitExpertConfig xc;  // its label options here, the rest below
  bool dump_noisy = false, dump_hidden = false;
  ExpertReplan replan = ExpertReplan::Restart;
  GaitKind kind = GaitKind::Scripted;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto number = [&](double& v) {
      if (i + 1 >= argc || !cmoe_tools::parse_number(argv[i + 1], v)) return false;
      ++i;
      return true;
    };
    bool bad = false;
    if (cmoe_tools::parse_expert_label_option(argc, argv, i, xc, bad)) {
      if (bad) return 2;
    }
    else if (a == "--terrain" && i + 1 < argc) terrain_name = argv[++i];
    else if (a == "--disturbances" && i + 1 < argc) disturbances = argv[++i];
    else if (a == "--expert-replan" && i + 1 < argc) expert_replan = argv[++i];
    else if (a == "--expert-kind" && i + 1 < argc) expert_kind = argv[++i];
    else if (a == "--expert-lift-wait" && number(lift_wait)) gait_config.lift_wait = lift_wait;
    else if (a == "--dump-labels" && i + 1 < argc) dump_path = argv[++i];
    else if (a == "--dump-noisy") dump_noisy = true;
    else if (a == "--dump-hidden") dump_hidden = true;
    else if (a == "--obs-noise" && i + 1 < argc) obs_noise = argv[++i];
    else if (a == "--start-pose" && i + 1 < argc) start_pose = argv[++i];
    else if (a == "--policy" && i + 1 < argc) policy_path = argv[++i];
    else if (a == "--policy-mix" && number(policy_mix)) {}
    else if (a == "--expert-gait" && i + 1 < argc) {
      std::string name;
      double x = 0;
      if (!cmoe_tools::parse_gait_override("--expert-gait", argv[++i], gait_config, name, x)) return 2;
    }
    else if (a == "--episodes" && number(episodes)) {}
    else if (a == "--steps" && number(max_steps)) {}
    else if (a == "--std" && number(std_dev)) {}
    else if (a == "--noise-correlation" && number(noise_rho)) {}
    else if (a == "--seed" && number(seed)) {}
    else if (a == "--difficulty" && number(difficulty)) {}
    else if (a == "-h" || a == "--help") {
      usage();
      return 0;
    } else {
      return usage();
    }
  }
  TerrainType terrain{};
  if (!cmoe_tools::parse_terrain(terrain_name, terrain)) {
    std::fprintf(stderr, "--terrain: unknown terrain '%s'\n", terrain_name.c_str());
    return 2;
  }
  if (!(episodes >= 1 && episodes <= 1e6 && max_steps >= 1 && max_steps <= 1e6 && std_dev >= 0 && std_dev <= 10 &&
        difficulty >= 0 && difficulty <= 1 && seed >= 0 && policy_mix >= 0 && policy_mix <= 1 && noise_rho >= 0 &&
        noise_rho < 1) ||
      (disturbances != "on" && disturbances != "off") || (start_pose != "randomised" && start_pose != "nominal") ||
      (obs_noise != "on" && obs_noise != "off") || (dump_hidden && dump_path.empty()) || !expert_replan_from_string(expert_replan, replan) ||
      !gait_kind_from_string(expert_kind, kind)) {
    std::fprintf(stderr, "--episodes, --steps: >= 1; --std in [0, 10]; --noise-correlation in [0, 1); --difficulty in [0, 1]; --seed >= 0;"
                         " --policy-mix in [0, 1]; --disturbances: on or off; --expert-replan: restart or continue;"
                         " --expert-kind: scripted or reactive;"
                         " --start-pose: randomised or nominal; --obs-noise: on or off; --dump-hidden: with"
                         " --dump-labels\n");
    return 2;
  }
  xc.replan = replan;
  xc.gait = gait_config;
  xc.gait_kind = kind;
  if (Status s = validate(xc); !s) {
    std::fprintf(stderr, "--expert-lift-wait, --expert-gait, --expert-label-bandwidth, --expert-smoothing: %s\n", s.message().c_str());
    return 2;
  }
  ActorCritic<float> model;
  if (!policy_path.empty() && !cmoe_tools::load_harness_model(policy_path, model)) return 1;
  const int n_modes = policy_path.empty() ? 6 : 7;
  const int dump_mode = dump_noisy ? 5 : policy_path.empty() ? 4 : 6;
  Rng terrain_rng(static_cast<std::uint64_t>(seed));
  auto field = std::make_shared<Heightfield>(make_runway(terrain, difficulty, terrain_rng).field);
  const RobotDescription robot = g1_description();
  TaskConfig tc;
  if (disturbances == "off") tc.randomization.disable_disturbances();
  if (start_pose == "nominal") tc.randomization.start_nominal();
  tc.obs_noise.enabled = obs_noise == "on";
  const int n_hidden = dump_hidden ? 24 : 0;
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> dump(nullptr, &std::fclose);
  if (!dump_path.empty()) {
    dump.reset(std::fopen(dump_path.c_str(), "wb"));
    const std::int32_t sizes[3] = {static_cast<std::int32_t>(make_observation_layout(tc.obs).actor_size), 12, n_hidden};
    const std::size_t n_sizes = dump_hidden ? 3 : 2;
    if (!dump || std::fwrite(dump_hidden ? "CMOELBL2" : "CMOELBL1", 1, 8, dump.get()) != 8 ||
        std::fwrite(sizes, sizeof(std::int32_t), n_sizes, dump.get()) != n_sizes) {
      std::fprintf(stderr, "--dump-labels: cannot write %s\n", dump_path.c_str());
      return 1;
    }
  }
  std::printf("# the training task on a %s runway (difficulty %.2f), %g episodes of at most %g steps%s%s\n",
              terrain_name.c_str(), difficulty, episodes, max_steps, disturbances == "off" ? ", no disturbances" : "",
              obs_noise == "off" ? ", no observation noise" : "");
  std::printf("%-12s %9s %12s %12s %9s   %s\n", "controller", "length", "reward/step", "worst step", "speed",
              "falls: body contact/tilt/gap");
  const char* names[] = {"zero", "noise", "aware", "aware_pd", "expert", "expert_noise", "policy"};
  std::array<Probe, 7> probes{};
  std::array<Index, 7> replans{};
  double label_mse = 0;
  for (int mode = 0; mode < n_modes; ++mode) {
    KinematicHarness sim;
    if (Status s = sim.set_terrain(field); !s) {
      std::fprintf(stderr, "%s\n", s.message().c_str());
      return 1;
    }
    LocomotionTask<KinematicHarness> task(tc, robot);
    if (Status s = task.bind(sim); !s) {
      std::fprintf(stderr, "%s\n", s.message().c_str());
      return 1;
    }
    Rng rng(static_cast<std::uint64_t>(seed) + 1);
    Probe& p = probes[static_cast<std::size_t>(mode)];
    Vector<double> a = Vector<double>::Zero(12), q(12), qd(12), label_noise = Vector<double>::Zero(12);
    JointCommand held = JointCommand::zeros(12);
    GaitExpert<KinematicHarness> expert(xc);
    Vector<float> obs(task.layout().actor_size), record(task.layout().actor_size + n_hidden + 13), hidden(n_hidden);
    const BatchController policy = mode == 6 ? model_controller(model, 1) : BatchController{};
    Matrix<float> obs_batch(task.layout().actor_size, 1), mean;
    for (int e = 0; e < static_cast<int>(episodes); ++e) {
      EpisodeSpec sp;
      sp.x = 1.0;
      sp.y = 1.5;
      sp.terrain = terrain;
      sp.difficulty = difficulty;
      task.reset(sim, sp, rng);
      WalkingGait gait(xc.gait, xc.gait_kind);
      gait.reset(sim);
      expert.reset(sim);
      for (int t = 0; t < static_cast<int>(max_steps); ++t) {
        a.setZero();
        StepOutcome o;
        if (mode == 1) {
          for (Index i = 0; i < 12; ++i) a(i) = std_dev * rng.normal();
          o = task.step(sim, a, rng);
        } else if (mode == 0) {
          o = task.step(sim, a, rng);
        } else if (mode == 2) {
          o = task.step_with_commands(sim, a, [&](const KinematicHarness& h, JointCommand& c) { gait.command(h, c); }, rng);
        } else if (mode >= 4) {
          expert.label(sim, robot, a, &task.state().action, task.action_delay());
          if ((mode == dump_mode && dump) || mode == 6) task.actor_observation(obs);
          if (mode == dump_mode && dump) {
            // the state the observation does not carry (none without --dump-hidden; see the
            // file comment)
            if (dump_hidden) {
              const Eigen::Vector2d tip = sim.tip_displacement(), tip_v = sim.tip_velocity(), zx = sim.zmp_excess(),
                                    gains = task.gain_scales();
              const Eigen::Vector3d& v = task.state().base_lin_vel;
              Eigen::Vector2d tilt[2];
              for (int k = 0; k < 2; ++k) {
                Eigen::Vector3d pin_p;
                Eigen::Matrix3d pin_R;
                tilt[k] = sim.foot_pin(k, pin_p, pin_R) ? Eigen::Vector2d(pin_R.col(2).head<2>()) : Eigen::Vector2d::Zero();
              }
              hidden << static_cast<float>(sim.foot(0).contact), static_cast<float>(sim.foot(1).contact),
                  static_cast<float>(sim.double_support()), static_cast<float>(sim.stance_foot()), tip.cast<float>(),
                  tip_v.cast<float>(), zx.cast<float>(), v.cast<float>(), static_cast<float>(sim.mass()),
                  gains.cast<float>(), static_cast<float>(sim.blend_weight()),
                  static_cast<float>(std::min(1.0, sim.pin_age(0))), static_cast<float>(std::min(1.0, sim.pin_age(1))),
                  tilt[0].cast<float>(), tilt[1].cast<float>(),
                  static_cast<float>(wrap_to_pi(yaw_wxyz(sim.base_pose().quat_wxyz) - expert.teacher().heading()));
            }
            record << obs, hidden, a.cast<float>(), static_cast<float>(e);
            if (std::fwrite(record.data(), sizeof(float), static_cast<std::size_t>(record.size()), dump.get()) !=
                static_cast<std::size_t>(record.size())) {
              std::fprintf(stderr, "--dump-labels: cannot write %s\n", dump_path.c_str());
              return 1;
            }
          }
          if (mode == 5 && noise_rho == 0) {
            // (one multiply-add per joint, as before the correlation: the same draws and rounding)
            for (Index i = 0; i < 12; ++i) a(i) += std_dev * rng.normal();
          } else if (mode == 5) {
            // AR(1) per joint, of standard deviation std_dev whatever the correlation, each
            // episode starting from a draw of the stationary distribution
            const double fresh = std::sqrt(1 - noise_rho * noise_rho);
            for (Index i = 0; i < 12; ++i) {
              const double z = std_dev * rng.normal();
              label_noise(i) = t == 0 ? z : noise_rho * label_noise(i) + fresh * z;
              a(i) += label_noise(i);
            }
          }
          if (mode == 6) {
            obs_batch.col(0) = obs;
            policy(obs_batch, mean);
            for (Index i = 0; i < 12; ++i) {
              const double m = static_cast<double>(mean(i, 0));
              label_mse += (m - a(i)) * (m - a(i)) / 12;
              a(i) = policy_mix * a(i) + (1 - policy_mix) * m;
            }
          }
          o = task.step_with_commands(sim, a, [&](const KinematicHarness& h, JointCommand&) { expert.observe(h); }, rng);
        } else {
          // the action whose targets give, with the nominal gains and no feed-forward torque,
          // the torque the gait asks for at the start of the policy step (a copy of the gait
          // answers, so that its clock is not advanced twice)
          WalkingGait look = gait;
          JointCommand g = JointCommand::zeros(12);
          look.command(sim, g);
          sim.joint_positions(q);
          sim.joint_velocities(qd);
          for (Index i = 0; i < 12; ++i) {
            const JointSpec& j = robot.joints[static_cast<std::size_t>(i)];
            const double tau = g.kp(i) * (g.q(i) - q(i)) + g.kd(i) * (g.qd(i) - qd(i)) + g.tau_ff(i);
            a(i) = (q(i) + (tau + j.kd * qd(i)) / j.kp - j.default_position) / robot.action_scale;
          }
          // the task runs the action (its delay and gain factors included); the gait's clock
          // advances with the physics steps
          o = task.step_with_commands(
              sim, a,
              [&](const KinematicHarness& h, JointCommand& c) {
                held = c;
                gait.command(h, held);
              },
              rng);
        }
        p.steps += 1;
        p.reward += o.reward;
        p.worst = std::min(p.worst, o.reward);
        p.vx += sim.base_twist().linear.x();
        for (int k = 0; k < kRewardTermCount; ++k) p.terms[static_cast<std::size_t>(k)] += task.last_reward().terms[static_cast<std::size_t>(k)];
        if (o.terminated || o.truncated) {
          if (o.end == EpisodeEnd::IllegalContact) p.falls[0] += 1;
          if (o.end == EpisodeEnd::Tilt) p.falls[1] += 1;
          if (o.end == EpisodeEnd::FellIntoGap) p.falls[2] += 1;
          break;
        }
      }
      p.episodes += 1;
    }
    replans[static_cast<std::size_t>(mode)] = expert.replans();
    std::printf("%-12s %9.1f %12.5f %12.4f %7.3f m/s   %ld/%ld/%ld\n", names[mode], p.steps / p.episodes, p.reward / p.steps,
                p.worst, p.vx / p.steps, static_cast<long>(p.falls[0]), static_cast<long>(p.falls[1]),
                static_cast<long>(p.falls[2]));
  }
  std::printf("(the %s expert, %s labels%s, took up its plan again %ld and %ld times in %g episodes, without and with"
              " the noise: %s; label smoothing %.2f, tracking bandwidth %.1f rad/s; noise std %.3f, correlation %.2f)\n",
              to_string(xc.gait_kind), to_string(xc.label), xc.label_after_delay ? " after the delay" : "", static_cast<long>(replans[4]), static_cast<long>(replans[5]), episodes,
              expert_replan.c_str(), xc.label_smoothing, xc.gait.tracking_bandwidth, std_dev, noise_rho);
  if (n_modes == 7)
    std::printf("(policy %s, mixed with the labels by %.2f: mse(mean, label) %.4f per step; the expert took up its plan"
                " again %ld times)\n",
                policy_path.c_str(), policy_mix, label_mse / probes[6].steps, static_cast<long>(replans[6]));
  std::printf("\nper step, by term:\n%-24s", "term");
  for (int m = 0; m < n_modes; ++m) std::printf(" %12s", names[m]);
  std::printf("\n");
  for (int k = 0; k < kRewardTermCount; ++k) {
    std::printf("%-24s", to_string(static_cast<RewardTerm>(k)));
    for (int m = 0; m < n_modes; ++m)
      std::printf(" %+12.5f", probes[static_cast<std::size_t>(m)].terms[static_cast<std::size_t>(k)] / probes[static_cast<std::size_t>(m)].steps);
    std::printf("\n");
  }
  return 0;
}
