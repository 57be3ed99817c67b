// SPDX-License-Identifier: BSD-3-Clause
// cmoe_train: trains a Base, Vanilla MoE or CMoE policy on the kinematic harness with the CMoE
// update (PPO, the estimators' losses, CMoE's contrastive loss), on the paper's 8 terrains with
// the terrain curriculum.
//
//   cmoe_train [--variant cmoe|vanilla_moe|base] [--size official|small] [--envs N]
//              [--iterations K] [--steps T] [--threads T] [--seed S] [--out DIR]
//              [--checkpoint-every K] [--resume CHECKPOINT] [--quiet]
//              [--init-std X] [--epochs N] [--lr X] [--lr-schedule adaptive|fixed] [--entropy-coef X]
//              [--fixed-std]
//              [--policy-latent sample|mean] [--actor-hidden A,B,..] [--critic-hidden A,B,..]
//              [--only-positive-rewards on|off] [--reward TERM=WEIGHT]...
//              [--imitation COEF] [--imitation-iterations K] [--imitation-hold H] [--expert-share F]
//              [--commands mixed|forward] [--expert-mix environments|actions] [--expert-iterations K]
//              [--expert-replan continue|restart] [--expert-lift-wait F] [--disturbances on|off]
//              [--start-pose randomised|nominal]
//              [--expert-kind scripted|reactive]
//              [--harness NAME=VALUE]... [--expert-gait NAME=VALUE]... [--expert-observed executed|policy]
//              [--expert-smoothing S] [--imitation-replay N] [--imitation-replay-steps K]
//              [--init-model MODEL] [--critic-warmup K] [--set-std X]
//
// --size small (the default) is the configuration for a 2-core machine (see small_config);
// --size official is the authors' sizes and settings. The flags after --quiet override either.
//
// --imitation COEF adds COEF mse(mu, label) to the update's loss, the label being the
// terrain-aware scripted gait's action at every state the policy visits (sim/gait_expert.hpp:
// the policy drives, the gait labels, as in DAgger); the weight holds for the first H
// iterations (--imitation-hold, 0 by default), then falls linearly to 0 at iteration K
// (--imitation-iterations, all of them by default): PPO alone after it, the reward taking
// over from the labels between H and K. With
// --expert-share F the gait takes part in acting, F at first, falling linearly to 0 at iteration
// K (--expert-iterations, --imitation-iterations by default): with --expert-mix environments
// (the default) a share F of the environments acts on the gait's labels plus the policy's
// noise, with --expert-mix actions every environment acts on F label + (1 - F) mean plus the
// noise (DAgger's mixture policy, rl/runner.hpp); the states visited stay near a walk.
// --expert-replan: where the robot has left the gait's plan, the gait starts from the
// beginning (restart, the default) or takes the plan up again keeping its stepping phase
// (continue; sim/gait_expert.hpp). --expert-lift-wait F (0 by default: off) holds the gait's
// swing clock at the share F of a swing whose foot the robot has not lifted, until it does
// (ScriptedGaitConfig::lift_wait): the labels keep asking for the same foot instead of moving
// on to the other one while the robot stands. --expert-kind reactive labels with the reactive
// gait instead (sim/reactive_gait.hpp: no clock, no plan; its labels depend on the state
// alone, and --expert-replan and --expert-lift-wait have nothing to act on).
// --expert-label targets labels with the gait's joint targets, their feed-forward and
// --expert-label-bandwidth W of feedback on them through the PD, instead of the gait's
// computed torque (torque, the default; GaitExpertConfig::label, sim/gait_expert.hpp);
// shooting with the held target whose step ends where the gait's does, and --expert-label-delay
// 1 works any label out after the task's action delay. Not in the
// paper: the harness's own shortcut to walking on 2 cores (docs/results.md). --commands
// forward draws only the hard commands (straight ahead, 0.3-1 m/s), which the gait's walk
// ahead matches. --disturbances off trains without the random forces on the base and the
// pushes (the rest of the randomisation stays): the scripted gait has no balance feedback, and
// under them its labels topple the robot (docs/results.md); the benchmark runs without them.
// --start-pose nominal starts every episode from the default joint angles instead of the
// authors' q0 x U(0.5, 1.5) (RandomizationConfig::initial_q_scale_min/max): from some of those
// poses the robot tips over backwards within the first second whatever the gaits do
// (docs/results.md); the benchmark starts from the default pose.
// --harness NAME=VALUE sets a parameter of the harness the environments run (as cmoe_benchmark's
// flag of the same name; recorded in the metadata), e.g. joint_compliance=0: the harness
// before it closed the double-support chain in the joints, on which feet on the ground slide
// where the legs disagree (docs/results.md). --expert-gait NAME=VALUE sets a parameter of the
// expert's terrain-aware gait (cmoe::set_gait_parameter's names, as cmoe_benchmark's --gait;
// recorded in the metadata); --expert-lift-wait F is --expert-gait lift_wait=F.
// --expert-observed policy: where the expert takes part in acting, the observation's action
// entries show the policy's own sample instead of the executed action (rl/runner.hpp,
// ExpertObserved), so that the learner's history holds its own actions, not the expert's.
// --expert-smoothing S (0 by default) moves every label towards the action executed at the
// previous step, S of the way (GaitExpertConfig::label_smoothing): the labels' step-to-step
// jumps shrink by 1 - S.
// --imitation-replay N keeps the last N samples' observations and labels (DAgger's aggregated
// data set; 0, the default: none) and --imitation-replay-steps K (with it) adds K steps of the
// imitation loss alone per iteration on minibatches drawn from them (PpoConfig::
// imitation_replay); the replay's mean loss is the log's replay_loss. A resumed run starts
// with an empty buffer.
// --init-model MODEL starts a new run (iteration 0, fresh optimisers and environments) from
// the networks of a model file, e.g. a policy fitted to demonstrations by tools/fit_policy.py;
// the variant and sizes are the file's. --critic-warmup K: the iterations before iteration K (counted from the run's first, as the
// schedules above) train the critics alone (PpoConfig::train_policy; the policy acts and keeps
// its parameters), so that PPO's first advantages come from a critic that knows the policy;
// for a policy started with --init-model. --set-std X sets the action std of every joint of the
// loaded model (--init-model or --resume) to X (a fitted policy keeps the std of the model it
// was fitted from).
//
// Writes DIR/log.csv (one row per iteration: the reward, the terrain level and the update's
// losses, for tools/plot_analysis.py --training), DIR/checkpoint.cmoe every K iterations and at
// the end (a model file with the optimisers, the random streams and the environments' levels:
// --resume continues from it), DIR/model.cmoe (the policy, for cmoe_benchmark / cmoe_analyze).
// A progress bar with the ETA and live statistics goes to stderr.
//
// Deterministic per seed and thread count: the environments draw from one stream each and the
// update's matrix products split their work by blocks, not by sums. A resumed run continues
// the model, the optimisers, the learning rate, the random streams and the curriculum levels;
// the episodes in flight when the checkpoint was written start again.

#include "cmoe/io/checkpoint_formats.hpp"
#include "cmoe/io/model_file.hpp"
#include "cmoe/io/policy_formats.hpp"
#include "cmoe/rl/runner.hpp"
#include "cmoe/sim/vec_env.hpp"
#include "tool_args.hpp"
#include "tool_harness_args.hpp"

#include <nlohmann/json.hpp>

#if defined(CMOE_TOOLS_HAVE_OPENMP)
#include <omp.h>
#endif
#include <unistd.h>  // isatty

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <cstdio>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

namespace {

int usage() {
  std::fprintf(stderr,
               "usage: cmoe_train [--variant cmoe|vanilla_moe|base] [--size official|small] [--envs N]\n"
               "         [--iterations K] [--steps T] [--threads T] [--seed S] [--out DIR]\n"
               "         [--checkpoint-every K] [--resume CHECKPOINT] [--quiet]\n"
               "         [--init-std X] [--epochs N] [--lr X] [--lr-schedule adaptive|fixed] [--entropy-coef X]\n"
               "         [--fixed-std]\n"
               "         [--policy-latent sample|mean] [--actor-hidden A,B,..] [--critic-hidden A,B,..]\n"
               "         [--only-positive-rewards on|off] [--reward TERM=WEIGHT]...\n"
               "         [--imitation COEF] [--imitation-iterations K] [--imitation-hold H] [--expert-share F]\n"
               "         [--commands mixed|forward] [--expert-mix environments|actions] [--expert-iterations K]\n"
               "         [--expert-replan continue|restart] [--expert-lift-wait F] [--disturbances on|off]\n"
               "         [--start-pose randomised|nominal]\n"
               "         [--expert-kind scripted|reactive] [--expert-label torque|targets|shooting] [--expert-label-bandwidth W]\n"
               "         [--expert-label-delay 0|1]\n"
               "         [--harness NAME=VALUE]... [--expert-gait NAME=VALUE]... [--expert-observed executed|policy]\n"
               "         [--expert-smoothing S] [--imitation-replay N] [--imitation-replay-steps K]\n"
               "         [--init-model MODEL] [--critic-warmup K] [--set-std X]\n");
  return 2;
}

// The configuration for a 2-core machine: the authors' structure with a quarter of their
// expert widths (the estimators, gate and contrastive head as theirs), Base widened to about
// the mixture's actor parameters. With it (main's defaults for --size small): init_std 0.5,
// 3 epochs, z_H's mean in the policy and only-positive rewards (legged_gym's default, which the
// authors turn off). Why: with std 1 and the authors' unclipped rewards the exploration noise
// makes every step's reward negative, and PPO learns to end episodes early; the KL of a sampled
// z_H keeps the adaptive learning rate at its floor; and the update is 90 % of an iteration,
// so 3 epochs and narrower critics buy twice the iterations.
cmoe::ActorCriticConfig small_config(cmoe::PolicyVariant v) {
  cmoe::ActorCriticConfig c = cmoe::official_config(v);
  c.actor_hidden = {128, 64, 32};
  c.critic_hidden = {128, 64, 32};
  if (v == cmoe::PolicyVariant::Base) {
    c.actor_hidden = {256, 192, 96};
    c.critic_hidden = {256, 128, 64};
  }
  return c;
}

// "512,256,128" -> the widths; false for anything else
bool parse_widths(const char* text, std::vector<cmoe::Index>& out) {
  out.clear();
  std::string s = text, item;
  std::size_t start = 0;
  while (start <= s.size()) {
    const std::size_t comma = std::min(s.find(',', start), s.size());
    double v = 0;
    item = s.substr(start, comma - start);
    if (!cmoe_tools::parse_number(item.c_str(), v) || !(v >= 1 && v <= 65536) || v != static_cast<double>(static_cast<long>(v)))
      return false;
    out.push_back(static_cast<cmoe::Index>(v));
    start = comma + 1;
  }
  return !out.empty() && out.size() <= 16;
}

std::string duration(double s) {
  char b[32];
  if (!(s >= 0) || s > 1e7) return "?";
  if (s < 60) std::snprintf(b, sizeof b, "%.0fs", s);
  else if (s < 3600) std::snprintf(b, sizeof b, "%dm%02ds", static_cast<int>(s) / 60, static_cast<int>(s) % 60);
  else std::snprintf(b, sizeof b, "%dh%02dm", static_cast<int>(s) / 3600, (static_cast<int>(s) / 60) % 60);
  return b;
}

}  // namespace

int main(int argc, char** argv) {
  std::string variant_name = "cmoe", size = "small", out = "train", resume, init_model;
  std::string schedule = "adaptive", latent, positive, commands = "mixed", disturbances = "on", expert_mix = "environments",
              start_pose = "randomised";
  std::string expert_replan = "restart", expert_observed = "executed", expert_kind = "scripted";
  cmoe::ExpertReplan replan = cmoe::ExpertReplan::Restart;
  cmoe::GaitKind gait_kind = cmoe::GaitKind::Scripted;
  cmoe::GaitExpertConfig expert_labels;  // (the label options: --expert-label, -label-bandwidth, -smoothing)
  double envs = 256, iterations = 500, steps = 24, threads = 2, seed = 1, every = 25;
  const double unset = std::numeric_limits<double>::quiet_NaN();
  double init_std = unset, epochs = unset, lr = unset, imitation = 0, imitation_iterations = unset, expert_share = 0, entropy_coef = unset;
  double expert_iterations = unset, imitation_hold = 0, lift_wait = 0, replay = 0, replay_steps = 0, critic_warmup = 0,
         set_std = unset;
  std::vector<cmoe::Index> actor_hidden, critic_hidden;
  std::vector<std::pair<cmoe::RewardTerm, double>> reward_weights;  // --reward, in order
  bool quiet = false, fixed_std = false;
  cmoe::HarnessConfig harness;
  nlohmann::json harness_overrides = nlohmann::json::object();
  cmoe::ScriptedGaitConfig expert_gait = cmoe::GaitExpertConfig{}.gait;
  nlohmann::json gait_overrides = nlohmann::json::object();
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto number = [&](double& v) {
      if (i + 1 >= argc || !cmoe_tools::parse_number(argv[i + 1], v)) return false;
      ++i;
      return true;
    };
    bool bad = false;
    if (cmoe_tools::parse_expert_label_option(argc, argv, i, expert_labels, bad)) {
      if (bad) return 2;
    }
    else if (a == "--variant" && i + 1 < argc) variant_name = argv[++i];
    else if (a == "--size" && i + 1 < argc) size = argv[++i];
    else if (a == "--out" && i + 1 < argc) out = argv[++i];
    else if (a == "--resume" && i + 1 < argc) resume = argv[++i];
    else if (a == "--init-model" && i + 1 < argc) init_model = argv[++i];
    else if (a == "--quiet") quiet = true;
    else if (a == "--fixed-std") fixed_std = true;
    else if (a == "--only-positive-rewards" && i + 1 < argc) positive = argv[++i];
    else if (a == "--harness" && i + 1 < argc) {
      // NAME=VALUE: a HarnessConfig parameter (cmoe::set_harness_parameter's names)
      std::string name;
      double x = 0;
      if (!cmoe_tools::parse_harness_override(argv[++i], harness, name, x)) return 2;
      harness_overrides[name] = x;
    }
    else if (a == "--expert-gait" && i + 1 < argc) {
      // NAME=VALUE: a ScriptedGaitConfig parameter of the expert's gait (cmoe::set_gait_parameter's names)
      std::string name;
      double x = 0;
      if (!cmoe_tools::parse_gait_override("--expert-gait", argv[++i], expert_gait, name, x)) return 2;
      gait_overrides[name] = x;
    }
    else if (a == "--reward" && i + 1 < argc) {
      // TERM=WEIGHT: the weight before the dt scaling, as in the paper's table
      const std::string kv = argv[++i];
      const std::size_t eq = kv.find('=');
      cmoe::RewardTerm t{};
      double w = 0;
      if (eq == std::string::npos || !cmoe::reward_term_from_string(kv.substr(0, eq), t) ||
          !cmoe_tools::parse_number(kv.substr(eq + 1).c_str(), w)) {
        std::fprintf(stderr, "--reward %s: expected TERM=WEIGHT with TERM one of", kv.c_str());
        for (int k = 0; k < cmoe::kRewardTermCount; ++k) std::fprintf(stderr, " %s", cmoe::to_string(static_cast<cmoe::RewardTerm>(k)));
        std::fprintf(stderr, "\n");
        return 2;
      }
      reward_weights.emplace_back(t, w);
    }
    else if (a == "--lr-schedule" && i + 1 < argc) schedule = argv[++i];
    else if (a == "--commands" && i + 1 < argc) commands = argv[++i];
    else if (a == "--disturbances" && i + 1 < argc) disturbances = argv[++i];
    else if (a == "--start-pose" && i + 1 < argc) start_pose = argv[++i];
    else if (a == "--imitation" && number(imitation)) {}
    else if (a == "--expert-share" && number(expert_share)) {}
    else if (a == "--expert-mix" && i + 1 < argc) expert_mix = argv[++i];
    else if (a == "--expert-iterations" && number(expert_iterations)) {}
    else if (a == "--expert-replan" && i + 1 < argc) expert_replan = argv[++i];
    else if (a == "--expert-kind" && i + 1 < argc) expert_kind = argv[++i];
    else if (a == "--expert-observed" && i + 1 < argc) expert_observed = argv[++i];
    else if (a == "--imitation-replay" && number(replay)) {}
    else if (a == "--imitation-replay-steps" && number(replay_steps)) {}
    else if (a == "--critic-warmup" && number(critic_warmup)) {}
    else if (a == "--set-std" && number(set_std)) {}
    else if (a == "--expert-lift-wait" && number(lift_wait)) {
      expert_gait.lift_wait = lift_wait;
      gait_overrides["lift_wait"] = lift_wait;
    }
    else if (a == "--entropy-coef" && number(entropy_coef)) {}
    else if (a == "--imitation-iterations" && number(imitation_iterations)) {}
    else if (a == "--imitation-hold" && number(imitation_hold)) {}
    else if (a == "--policy-latent" && i + 1 < argc) latent = argv[++i];
    else if (a == "--actor-hidden" && i + 1 < argc && parse_widths(argv[i + 1], actor_hidden)) ++i;
    else if (a == "--critic-hidden" && i + 1 < argc && parse_widths(argv[i + 1], critic_hidden)) ++i;
    else if (a == "--init-std" && number(init_std)) {}
    else if (a == "--epochs" && number(epochs)) {}
    else if (a == "--lr" && number(lr)) {}
    else if (a == "--envs" && number(envs)) {}
    else if (a == "--iterations" && number(iterations)) {}
    else if (a == "--steps" && number(steps)) {}
    else if (a == "--threads" && number(threads)) {}
    else if (a == "--seed" && number(seed)) {}
    else if (a == "--checkpoint-every" && number(every)) {}
    else if (a == "-h" || a == "--help") {
      usage();
      return 0;
    } else {
      return usage();
    }
  }
  cmoe::PolicyVariant variant{};
  if (!cmoe::policy_variant_from_string(variant_name, variant)) {
    std::fprintf(stderr, "--variant: unknown variant '%s' (cmoe, vanilla_moe, base)\n", variant_name.c_str());
    return 2;
  }
  if (size != "official" && size != "small") {
    std::fprintf(stderr, "--size: '%s' is not official or small\n", size.c_str());
    return 2;
  }
  if (!(iterations >= 1 && iterations <= 1e7) || !(every >= 1) || !(seed >= 0)) {
    std::fprintf(stderr, "--iterations, --checkpoint-every: at least 1; --seed: >= 0\n");
    return 2;
  }
  if (!cmoe_tools::make_out_dir(out)) return 1;

  // what --size small changes besides the widths (each overridable): see small_config
  const bool small = size == "small";
  if (latent.empty()) latent = small ? "mean" : "sample";
  if (positive.empty()) positive = small ? "on" : "off";
  if (std::isnan(init_std)) init_std = small ? 0.5 : 1.0;
  if (std::isnan(epochs)) epochs = small ? 3 : 5;
  if (!(init_std > 0 && init_std < 100) || !(epochs >= 1 && epochs <= 1000 && epochs == static_cast<int>(epochs)) ||
      !(std::isnan(lr) || (lr > 0 && lr < 1)) || !(std::isnan(entropy_coef) || (entropy_coef >= 0 && entropy_coef < 10))) {
    std::fprintf(stderr, "--init-std: in (0, 100); --epochs: an integer in [1, 1000]; --lr: in (0, 1); --entropy-coef: in [0, 10)\n");
    return 2;
  }
  if ((schedule != "adaptive" && schedule != "fixed") || (latent != "sample" && latent != "mean") ||
      (positive != "on" && positive != "off")) {
    std::fprintf(stderr, "--lr-schedule: adaptive or fixed; --policy-latent: sample or mean; --only-positive-rewards: on or off\n");
    return 2;
  }
  if (std::isnan(imitation_iterations)) imitation_iterations = iterations;
  if (std::isnan(expert_iterations)) expert_iterations = imitation_iterations;
  if (!(imitation >= 0 && imitation <= 1e6) || !(imitation_iterations >= 1) || !(expert_iterations >= 1) ||
      !(imitation_hold >= 0 && imitation_hold < imitation_iterations) ||
      !(expert_share >= 0 && expert_share <= 1) || (expert_share > 0 && !(imitation > 0)) ||
      (expert_mix != "environments" && expert_mix != "actions") || !cmoe::expert_replan_from_string(expert_replan, replan) ||
      !cmoe::gait_kind_from_string(expert_kind, gait_kind) || (commands != "mixed" && commands != "forward") || (expert_observed != "executed" && expert_observed != "policy") ||
      (disturbances != "on" && disturbances != "off") || (start_pose != "randomised" && start_pose != "nominal")) {
    std::fprintf(stderr, "--imitation: in [0, 1e6]; --imitation-iterations, --expert-iterations: at least 1; --imitation-hold: in [0, --imitation-iterations); --expert-share: in [0, 1],"
                         " with --imitation; --expert-mix: environments or actions; --expert-replan: continue or restart; --expert-kind: scripted or reactive; --expert-observed: executed or policy; --commands: mixed or forward; --disturbances: on or off; --start-pose: randomised or nominal\n");
    return 2;
  }
  if (!(critic_warmup >= 0 && critic_warmup <= 1e7 && critic_warmup == std::floor(critic_warmup)) ||
      (!std::isnan(set_std) && !(set_std > 0 && set_std < 100 && !(resume.empty() && init_model.empty()))) ||
      (!resume.empty() && !init_model.empty())) {
    std::fprintf(stderr, "--critic-warmup: a whole number of iterations >= 0; --set-std: in (0, 100), with --resume or --init-model;"
                         " --resume and --init-model: not both\n");
    return 2;
  }
  const bool only_positive = positive == "on";
  // the model: fresh, or the checkpoint's
  cmoe::Rng rng(static_cast<std::uint64_t>(seed));
  cmoe::ActorCritic<float> model;
  const std::string& model_file = resume.empty() ? init_model : resume;
  if (model_file.empty()) {
    cmoe::ActorCriticConfig mc = small ? small_config(variant) : cmoe::official_config(variant);
    mc.init_std = init_std;
    if (!actor_hidden.empty()) mc.actor_hidden = actor_hidden;
    if (!critic_hidden.empty()) mc.critic_hidden = critic_hidden;
    if (cmoe::Status s = cmoe::validate(mc); !s) {
      std::fprintf(stderr, "%s\n", s.message().c_str());
      return 2;
    }
    model = cmoe::make_actor_critic<float>(mc, rng);
  } else {
    auto m = cmoe::io::load_model<cmoe::ActorCritic<float>>(model_file);
    if (!m) {
      std::fprintf(stderr, "%s\n", m.error().message().c_str());
      return 1;
    }
    model = std::move(m).value();
    variant_name = cmoe::to_string(model.config.variant);  // (the file's, whatever --variant said)
    if (!std::isnan(set_std)) model.std.setConstant(static_cast<float>(set_std));
  }
  // the environments
  cmoe::SimVecEnvConfig ec;
  ec.n_envs = static_cast<cmoe::Index>(envs);
  ec.threads = static_cast<cmoe::Index>(threads);
  ec.seed = static_cast<std::uint64_t>(seed);
  ec.task.rewards.only_positive = only_positive;
  if (commands == "forward") ec.task.commands.easy_fraction = 0.0;
  if (disturbances == "off") ec.task.randomization.disable_disturbances();
  if (start_pose == "nominal") ec.task.randomization.start_nominal();
  ec.expert = imitation > 0;
  ec.expert_config.replan = replan;
  ec.expert_config.gait_kind = gait_kind;
  ec.expert_config.label = expert_labels.label;
  ec.expert_config.label_bandwidth = expert_labels.label_bandwidth;
  ec.expert_config.label_after_delay = expert_labels.label_after_delay;
  ec.expert_config.gait = expert_gait;
  ec.expert_config.label_smoothing = expert_labels.label_smoothing;
  if (cmoe::Status s = cmoe::validate(ec.expert_config); !s) {  // (with or without --imitation)
    std::fprintf(stderr, "--expert-gait, --expert-smoothing, --expert-label-bandwidth: %s\n", s.message().c_str());
    return 2;
  }
  nlohmann::json weights = nlohmann::json::object();
  for (const auto& [t, w] : reward_weights) {
    ec.task.rewards.weight(t) = w;
    weights[cmoe::to_string(t)] = w;
  }
  auto env = cmoe::make_harness_vec_env<float>(ec, harness);
  if (!env) {
    std::fprintf(stderr, "%s\n", env.error().message().c_str());
    return 2;
  }
  cmoe::PpoConfig pc = cmoe::official_ppo_config();
  pc.n_steps = static_cast<cmoe::Index>(steps);
  pc.n_epochs = static_cast<cmoe::Index>(epochs);
  if (!std::isnan(lr)) pc.learning_rate = lr;
  if (!std::isnan(entropy_coef)) pc.entropy_coef = entropy_coef;
  pc.learn_std = !fixed_std;
  if (schedule == "fixed") pc.schedule = cmoe::LrSchedule::Fixed;
  pc.sample_policy_latent = latent == "sample";
  // the imitation weight (relative) and the expert's share at the start of iteration i
  // (0-based): 1 up to `from`, then linear to 0 at k (the weight from its hold, the share from 0)
  auto falling = [](std::int64_t i, double from, double k) {
    return std::clamp(1.0 - (static_cast<double>(i) - from) / (k - from), 0.0, 1.0);
  };
  auto anneal_at = [&](std::int64_t i) { return falling(i, imitation_hold, imitation_iterations); };
  auto share_at = [&](std::int64_t i) { return expert_share * falling(i, 0.0, expert_iterations); };
  const cmoe::ExpertMix mix = expert_mix == "actions" ? cmoe::ExpertMix::Actions : cmoe::ExpertMix::Environments;
  pc.imitation_coef = imitation;
  if (!(replay >= 0 && replay <= 67108864 && replay == std::floor(replay)) ||
      !(replay_steps >= 0 && replay_steps <= 100000 && replay_steps == std::floor(replay_steps)) ||
      (replay_steps > 0 && !(replay > 0 && imitation > 0))) {
    std::fprintf(stderr, "--imitation-replay: a whole number in [0, 2^26]; --imitation-replay-steps: a whole number in [0, 100000],"
                         " with --imitation-replay and --imitation\n");
    return 2;
  }
  pc.imitation_replay = static_cast<cmoe::Index>(replay);
  pc.imitation_replay_steps = static_cast<cmoe::Index>(replay_steps);
  auto runner = cmoe::make_on_policy_runner(model, *env.value(), pc);
  if (!runner) {
    std::fprintf(stderr, "%s\n", runner.error().message().c_str());
    return 2;
  }
  const cmoe::ExpertObserved observed = expert_observed == "policy" ? cmoe::ExpertObserved::Policy : cmoe::ExpertObserved::Executed;
  if (const cmoe::Status s = runner.value().set_expert_observed(observed); !s) {
    std::fprintf(stderr, "--expert-observed: %s\n", s.message().c_str());
    return 2;
  }
  cmoe::io::TrainingState state;
  state.run = {{"variant", variant_name}, {"size", size},   {"envs", ec.n_envs},
               {"steps", pc.n_steps},     {"seed", ec.seed}, {"threads", ec.threads},
               {"init_std", model.config.init_std}, {"actor_hidden", model.config.actor_hidden},
               {"critic_hidden", model.config.critic_hidden}, {"epochs", pc.n_epochs},
               {"learning_rate", pc.learning_rate}, {"lr_schedule", schedule}, {"entropy_coef", pc.entropy_coef}, {"fixed_std", fixed_std}, {"policy_latent", latent},
               {"only_positive_rewards", only_positive}, {"reward_weights", weights},
               {"imitation", imitation}, {"imitation_iterations", imitation_iterations},
               {"imitation_hold", imitation_hold}, {"expert_share", expert_share},
               {"expert_mix", expert_mix}, {"expert_iterations", expert_iterations},
               {"expert_replan", expert_replan}, {"expert_kind", expert_kind}, {"expert_label", cmoe::to_string(expert_labels.label)},
               {"expert_label_bandwidth", expert_labels.label_bandwidth},
               {"expert_label_after_delay", expert_labels.label_after_delay}, {"expert_lift_wait", expert_gait.lift_wait}, {"expert_gait", gait_overrides},
               {"expert_observed", cmoe::to_string(observed)}, {"expert_label_smoothing", expert_labels.label_smoothing},
               {"imitation_replay", pc.imitation_replay}, {"imitation_replay_steps", pc.imitation_replay_steps},
               {"init_model", init_model}, {"critic_warmup", critic_warmup}, {"set_std", std::isnan(set_std) ? nlohmann::json() : nlohmann::json(set_std)},
               {"harness", harness_overrides},
               {"commands", commands}, {"disturbances", disturbances},
               {"start_pose", start_pose}};
  if (!resume.empty()) {
    if (cmoe::Status s = cmoe::io::restore_checkpoint(resume, runner.value().ppo(), state); !s) {
      std::fprintf(stderr, "%s\n", s.message().c_str());
      return 1;
    }
    if (cmoe::Status s = env.value()->restore(state.levels, state.env_rngs); !s) {
      std::fprintf(stderr, "%s: %s (resume with the run's --envs)\n", resume.c_str(), s.message().c_str());
      return 1;
    }
    rng.set_state(state.rng);
  }
#if defined(CMOE_TOOLS_HAVE_OPENMP)
  Eigen::setNbThreads(static_cast<int>(threads));  // the update's products on every core
#endif
  const std::int64_t first = state.iteration, last = static_cast<std::int64_t>(iterations);
  const std::string log_path = out + "/log.csv";
  std::ofstream log(log_path, first > 0 ? std::ios::app : std::ios::trunc);
  if (!log) {
    std::fprintf(stderr, "%s: cannot write\n", log_path.c_str());
    return 1;
  }
  if (first == 0)
    log << "iteration,mean_reward,mean_episode_return,mean_episode_length,terrain_level,surrogate_loss,value_loss,"
           "contrastive_loss,estimator_loss,kl,learning_rate,action_std,collection_s,update_s,imitation_coef,imitation_loss,replay_loss\n";
  std::fprintf(stderr, "cmoe_train: %s (%s, %ld parameters), %ld environments x %ld steps, %ld threads, seed %ld, iterations %ld..%ld\n",
               variant_name.c_str(), size.c_str(), static_cast<long>(cmoe::parameter_count(model)), static_cast<long>(ec.n_envs),
               static_cast<long>(pc.n_steps), static_cast<long>(ec.threads), static_cast<long>(ec.seed), static_cast<long>(first),
               static_cast<long>(last));
  auto save = [&](std::int64_t done) {
    state.iteration = done;
    state.rng = rng.state();
    state.levels = env.value()->levels();
    state.env_rngs = env.value()->rng_states();
    if (cmoe::Status s = cmoe::io::save_checkpoint(out + "/checkpoint.cmoe", model, runner.value().ppo(), state); !s) {
      std::fprintf(stderr, "\n%s\n", s.message().c_str());
      return false;
    }
    return true;
  };
  const bool tty = isatty(2) != 0;
  const auto t0 = std::chrono::steady_clock::now();
  double reward_avg = 0;
  for (std::int64_t i = first; i < last; ++i) {
    const double coef = imitation * anneal_at(i);
    if (imitation > 0) {  // (the environments have an expert: ec.expert)
      (void)runner.value().set_imitation_coef(coef);
      (void)runner.value().set_expert_share(share_at(i), mix);
    }
    runner.value().ppo().set_train_policy(static_cast<double>(i) >= critic_warmup);
    const cmoe::IterationStats it = runner.value().iterate(rng);
    if (!it.update.status.ok()) std::fprintf(stderr, "\niteration %ld: %s\n", static_cast<long>(i), it.update.status.message().c_str());
    const double level = env.value()->mean_level();
    reward_avg = i == first ? it.mean_reward : 0.9 * reward_avg + 0.1 * it.mean_reward;
    char row[512];
    std::snprintf(row, sizeof row, "%ld,%.6g,%.6g,%.6g,%.4f,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.4g,%.3f,%.3f,%.4g,%.6g,%.6g\n", static_cast<long>(i + 1),
                  it.mean_reward, it.mean_episode_return, it.mean_episode_length, level, it.update.surrogate_loss,
                  it.update.value_loss, it.update.contrastive_loss, it.update.state_estimator_loss + it.update.terrain_estimator_loss,
                  it.update.kl_mean, it.update.learning_rate, static_cast<double>(model.std.mean()), it.collection_seconds,
                  it.update_seconds, coef, it.update.imitation_loss, it.update.replay_loss);
    log << row << std::flush;
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double per = elapsed / static_cast<double>(i + 1 - first);
    const double eta = per * static_cast<double>(last - i - 1);
    if (!quiet && (tty || (i + 1) % 10 == 0 || i + 1 == last)) {
      const int width = 24, filled = static_cast<int>(width * static_cast<double>(i + 1) / static_cast<double>(last));
      std::string bar(static_cast<std::size_t>(filled), '=');
      bar.resize(static_cast<std::size_t>(width), ' ');
      std::fprintf(stderr, "%s[%s] %ld/%ld %3.0f%% | %.2f s/it | ETA %s | reward %.4f | level %.2f | kl %.4f | lr %.1e | imit %.3f%s",
                   tty ? "\r" : "", bar.c_str(), static_cast<long>(i + 1), static_cast<long>(last),
                   100.0 * static_cast<double>(i + 1) / static_cast<double>(last), per, duration(eta).c_str(), reward_avg, level,
                   it.update.kl_mean, it.update.learning_rate, it.update.imitation_loss, tty ? "   " : "\n");
    }
    if ((i + 1) % static_cast<std::int64_t>(every) == 0 && i + 1 < last && !save(i + 1)) return 1;
  }
  if (!quiet && tty) std::fprintf(stderr, "\n");
  if (!save(last)) return 1;
  if (cmoe::Status s = cmoe::io::save_model(model, out + "/model.cmoe", cmoe::io::Encoding::MessagePack, {{"training", state.run}}); !s) {
    std::fprintf(stderr, "%s\n", s.message().c_str());
    return 1;
  }
  std::fprintf(stderr, "cmoe_train: wrote %s/model.cmoe, %s/checkpoint.cmoe and %s\n", out.c_str(), out.c_str(), log_path.c_str());
  return 0;
}
