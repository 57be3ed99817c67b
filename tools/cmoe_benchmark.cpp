// SPDX-License-Identifier: BSD-3-Clause
// cmoe_benchmark: the paper's runway benchmark on the kinematic harness for a model file or a
// built-in controller (zero: the default pose held; scripted: the scripted flat-ground gait at
// the physics rate; aware: the scripted gait with its terrain-aware footholds and swing;
// reactive: the reactive gait, which reads its phase from the state instead of a clock;
// expert: the reactive gait's labels for imitation executed as a policy's actions, the expert
// of tools/dagger.sh, what its students would do if exact: cmoe::run_benchmark_expert, on the
// terrain-aware gait's settings with --gait's on top, the harness only; --expert-label,
// --expert-label-bandwidth, --expert-smoothing and --expert-label-delay choose its labels as
// cmoe_reward_probe's flags of the same names do); MODEL
// is an actor-critic file or a policy file (its spec and test vector are checked);
// prints the paper-style table and writes it as JSON. `--sim mujoco` runs it in MuJoCo instead
// (when built with MuJoCo; any controller: the scripted gaits read MuJoCo's model through its adapter), `--sim both` in both and prints
// how the two agree robot by robot (same runways, spawn points and random streams).
//
//   cmoe_benchmark (MODEL | --controller zero|scripted|aware|reactive|expert) [--sim harness|mujoco|both]
//                  [--robots N] [--difficulty D] [--terrains a,b,..]
//                  [--seconds S] [--speed V] [--variants K] [--threads T] [--seed S]
//                  [--tilt-limit RAD] [--action-delay N] [--no-noise] [--randomization]
//                  [--harness NAME=VALUE]... [--gait NAME=VALUE]... [--json FILE]
//                  [--expert-label torque|targets|shooting] [--expert-label-bandwidth W] [--expert-smoothing S]
//                  [--expert-label-delay 0|1] [--handover-to-expert S | --handover-to-gait S]
// (--handover-to-expert S: MODEL (or --controller zero) drives each robot for S seconds, then the expert's labels,
// with --gait's and the label options, from the states it left: cmoe::run_benchmark_handover;
// --handover-to-gait S: then the reactive gait itself, at the physics rate, on the same settings;
// after the table, per terrain, the robots still up at the handover, how many of them fell and
// passed, and how many were tilted by more than 0.2 rad then, already falling (a standing robot's
// pelvis is pitched by 0.06-0.15 rad), and of them fell;
// --harness: a HarnessConfig parameter, cmoe::set_harness_parameter's names; --gait: a
// ScriptedGaitConfig parameter of the scripted controllers, cmoe::set_gait_parameter's names;
// for sweeps; --action-delay N: the task's action delay drawn per robot in [0, N] physics
// steps, 3 by default, as in training)

#include "cmoe/io.hpp"
#include "cmoe/sim.hpp"
#include "tool_bench_args.hpp"
#include "tool_harness_args.hpp"
#if defined(CMOE_TOOLS_HAVE_MUJOCO)
#include "cmoe/sim/mujoco_adapter.hpp"
#endif

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

namespace {

// a robot tilted by more than this at a handover is counted as already falling (rad)
constexpr double kTilted = 0.2;

int usage() {
  std::fprintf(stderr,
               "usage: cmoe_benchmark (MODEL | --controller zero|scripted|aware|reactive|expert) [--sim harness|mujoco|both]\n"
               "         [--robots N] [--difficulty D]\n"
               "         [--terrains flat,slope,stairs_up,stairs_down,discrete,gap,hurdle,mix1,mix2]\n"
               "         [--seconds S] [--speed V] [--variants K] [--threads T] [--seed S]\n"
               "         [--tilt-limit RAD] [--action-delay N] [--no-noise] [--randomization]\n"
               "         [--harness NAME=VALUE]... [--gait NAME=VALUE]... [--json FILE]\n"
               "         [--expert-label torque|targets|shooting] [--expert-label-bandwidth W] [--expert-smoothing S]\n"
               "         [--expert-label-delay 0|1] [--handover-to-expert S | --handover-to-gait S]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  cmoe::BenchmarkConfig c;
  cmoe::HarnessConfig hc;
  std::string model_path, controller, json_path, overrides, sim = "harness";
  std::vector<std::pair<std::string, double>> override_list, gait_list;
  std::vector<std::string> gait_kvs;  // applied once the controller is known
  cmoe::GaitExpertConfig xc;          // --controller expert: its label options
  bool label_options = false;
  double handover = -1;  // --handover-to-expert S, --handover-to-gait S
  bool to_gait = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    bool bad = false;
    if (cmoe_tools::parse_benchmark_option(argc, argv, i, c, bad)) {
      if (bad) return a == "--terrains" ? 2 : usage();
    }
    else if (cmoe_tools::parse_expert_label_option(argc, argv, i, xc, bad)) {
      if (bad) return 2;
      label_options = true;
    }
    else if (a == "--controller" && i + 1 < argc) controller = argv[++i];
    else if ((a == "--handover-to-expert" || a == "--handover-to-gait") && i + 1 < argc) {
      if (!cmoe_tools::parse_number(argv[++i], handover) || !(handover >= 0)) {
        std::fprintf(stderr, "%s: seconds >= 0, not '%s'\n", a.c_str(), argv[i]);
        return 2;
      }
      to_gait = a == "--handover-to-gait";
    }
    else if (a == "--sim" && i + 1 < argc) sim = argv[++i];
    else if (a == "--json" && i + 1 < argc) json_path = argv[++i];
    else if (a == "--harness" && i + 1 < argc) {
      const std::string kv = argv[++i];
      std::string name;
      double x = 0;
      if (!cmoe_tools::parse_harness_override(kv, hc, name, x)) return 2;
      overrides += (overrides.empty() ? "" : ", ") + kv;
      override_list.emplace_back(name, x);
    }
    else if (a == "--gait" && i + 1 < argc) {
      gait_kvs.emplace_back(argv[++i]);
    }
    else if (a == "-h" || a == "--help") {
      usage();
      return 0;
    } else if (!a.empty() && a[0] != '-' && model_path.empty()) {
      model_path = a;
    } else {
      return usage();
    }
  }
  if (model_path.empty() == controller.empty()) return usage();
  if (const cmoe::Status s = cmoe::validate(c); !s) {
    std::fprintf(stderr, "%s\n", s.message().c_str());
    return 2;
  }
  if (const cmoe::Status s = cmoe::validate(hc); !s) {
    std::fprintf(stderr, "--harness: %s\n", s.message().c_str());
    return 2;
  }
  std::function<cmoe::BatchController(cmoe::Index)> make;
  std::string who;
  if (!model_path.empty()) {
    cmoe::ActorCritic<float> model;
    if (!cmoe_tools::load_harness_model(model_path, model)) return 1;
    const cmoe::Index batch = (c.robots + c.threads - 1) / c.threads;
    make = [model, batch](cmoe::Index) { return cmoe::model_controller(model, batch); };
    who = model_path;
  } else if (controller == "zero") {
    make = [](cmoe::Index) { return cmoe::zero_controller(); };
    who = "zero action";
  } else if (controller == "scripted") {
    who = "scripted flat-ground gait";
  } else if (controller == "aware") {
    who = "scripted terrain-aware gait";
  } else if (controller == "reactive") {
    who = "reactive flat-ground gait";
  } else if (controller == "expert") {
    who = "reactive gait's labels as actions";
  } else {
    std::fprintf(stderr, "--controller: unknown controller '%s' (zero, scripted, aware, reactive, expert)\n", controller.c_str());
    return 2;
  }
  const bool handing = handover >= 0;
  if (handing && !make) {
    std::fprintf(stderr, "--handover-to-expert, --handover-to-gait: hand a MODEL's robots over, or the zero action's\n");
    return 2;
  }
  if (handing) {
    char buf[64];
    std::snprintf(buf, sizeof buf, ", then the reactive gait%s from %g s", to_gait ? "" : "'s labels", handover);
    who += buf;
  }
  // (a handover's expert is --controller expert's, with its gait and label options; its gait
  // is --controller reactive's with the terrain-aware settings)
  const bool expert = controller == "expert" || (handing && !to_gait);
  if (handing && to_gait && label_options) {
    std::fprintf(stderr, "--handover-to-gait: the gait has no labels (--handover-to-expert)\n");
    return 2;
  }
  const bool scripted = controller == "scripted" || controller == "aware" || controller == "reactive" || expert || handing;
  const cmoe::GaitKind kind = controller == "reactive" || expert || handing ? cmoe::GaitKind::Reactive : cmoe::GaitKind::Scripted;
  cmoe::ScriptedGaitConfig gait = controller == "aware" || expert || handing ? cmoe::terrain_aware_gait() : cmoe::ScriptedGaitConfig{};
  if (!gait_kvs.empty() && !scripted) {
    std::fprintf(stderr, "--gait: only for --controller scripted, aware, reactive or expert, or --handover-to-expert\n");
    return 2;
  }
  std::string gait_overrides;  // (for the header)
  for (const std::string& kv : gait_kvs) {
    std::string name;
    double x = 0;
    if (!cmoe_tools::parse_gait_override("--gait", kv, gait, name, x)) return 2;
    gait_list.emplace_back(name, x);
    gait_overrides += (gait_overrides.empty() ? "" : ", ") + kv;
  }
  if (const cmoe::Status s = cmoe::validate(gait); !s) {
    std::fprintf(stderr, "--gait: %s\n", s.message().c_str());
    return 2;
  }
  if (label_options && !expert) {
    std::fprintf(stderr, "--expert-label, --expert-label-bandwidth, --expert-smoothing, --expert-label-delay: only for --controller expert\n");
    return 2;
  }
  xc.gait = gait;
  xc.gait_kind = kind;
  if (const cmoe::Status s = cmoe::validate(xc); !s) {
    std::fprintf(stderr, "--expert-label-bandwidth, --expert-smoothing: %s\n", s.message().c_str());
    return 2;
  }
  std::string labels;  // (for the header)
  if (expert) {
    char buf[160];
    std::snprintf(buf, sizeof buf, ", labels %s", cmoe::to_string(xc.label));
    labels = buf;
    if (xc.label == cmoe::ExpertLabel::Targets) {
      std::snprintf(buf, sizeof buf, " (bandwidth %g rad/s)", xc.label_bandwidth);
      labels += buf;
    }
    if (xc.label_smoothing > 0) {
      std::snprintf(buf, sizeof buf, ", smoothing %g", xc.label_smoothing);
      labels += buf;
    }
    if (xc.label_after_delay) labels += ", after the delay";
  }
  if (sim != "harness" && sim != "mujoco" && sim != "both") {
    std::fprintf(stderr, "--sim: unknown simulator '%s' (harness, mujoco, both)\n", sim.c_str());
    return 2;
  }
  if (handing && sim != "harness") {
    std::fprintf(stderr, "--handover-to-expert, --handover-to-gait: the harness only\n");
    return 2;
  }
  if (expert && sim != "harness") {
    std::fprintf(stderr, "--controller expert: the harness only (its look-ahead runs on a copy of the simulator)\n");
    return 2;
  }
#if !defined(CMOE_TOOLS_HAVE_MUJOCO)
  if (sim != "harness") {
    std::fprintf(stderr, "--sim %s: this build has no MuJoCo (install libmujoco-dev libqhull-dev and reconfigure)\n", sim.c_str());
    return 2;
  }
#endif
  auto header = [&](const char* where, double secs) {
    std::printf("# %s in %s: %ld robots per terrain, difficulty %.2f, %.1f m/s for %.0f s (success: >= %.0f%% of it), tilt limit %.3f rad, "
                "action delay 0-%ld physics steps, noise %s, randomisation %s%s%s%s%s%s (%.1f s)\n",
                who.c_str(), where, static_cast<long>(c.robots), c.difficulty, c.speed, c.seconds, 100 * c.success_progress,
                c.tilt_limit, static_cast<long>(c.action_delay_max), c.observation_noise ? "on" : "off", c.randomization ? "on" : "off",
                overrides.empty() ? "" : ", harness ", overrides.c_str(), gait_overrides.empty() ? "" : ", gait ",
                gait_overrides.c_str(), labels.c_str(), secs);
  };
  cmoe::Result<cmoe::BenchmarkReport> report = cmoe::make_error(cmoe::ErrorCode::InvalidArgument, "sim", "a run", "none");
  if (sim != "mujoco") {
    const auto t0 = std::chrono::steady_clock::now();
    if (handing && to_gait) {
      report = cmoe::run_benchmark_handover(c, make, gait, kind, handover, hc);
    } else if (handing) {
      report = cmoe::run_benchmark_handover(c, make, xc, handover, hc);
    } else if (expert) {
      report = cmoe::run_benchmark_expert(c, xc, hc);
    } else {
      report = scripted ? cmoe::run_benchmark_scripted(c, gait, hc, kind) : cmoe::run_benchmark(c, make, hc);
    }
    if (!report) {
      std::fprintf(stderr, "%s\n", report.error().message().c_str());
      return 1;
    }
    header("the kinematic harness", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    std::fputs(cmoe::io::benchmark_table(report.value()).c_str(), stdout);
    if (handing) {
      // the robots the handover reached (those that ended before it are the model's), and what
      // became of them: the success rule counts the model's seconds too
      std::printf("# handed over at %g s: robots still up at the handover, and of them how many fell after it and how many passed;\n"
                  "# of those up, the ones tilted by more than %g rad at the handover (already falling), and how many of them fell\n",
                  handover, kTilted);
      for (const cmoe::TerrainResult& t : report.value().terrains) {
        long up = 0, fell = 0, passed = 0, tilted = 0, tilted_fell = 0;
        for (const cmoe::EpisodeRecord& e : t.episodes) {
          if (!(e.seconds > handover + 1e-9)) continue;
          const bool fall = e.end != cmoe::EpisodeEnd::TimeOut || e.left_runway;
          const bool tilt = e.handover_tilt > kTilted;
          ++up;
          fell += fall ? 1 : 0;
          passed += e.success ? 1 : 0;
          tilted += tilt ? 1 : 0;
          tilted_fell += tilt && fall ? 1 : 0;
        }
        std::printf("%-12s %4ld up, %4ld fell, %4ld passed; tilted %4ld, of them fell %4ld\n", t.name.c_str(), up, fell, passed,
                    tilted, tilted_fell);
      }
    }
  }
#if defined(CMOE_TOOLS_HAVE_MUJOCO)
  if (sim != "harness") {
    const auto t0 = std::chrono::steady_clock::now();
    cmoe::Result<cmoe::BenchmarkReport> mj = scripted ? cmoe::run_benchmark_mujoco_scripted(c, gait, {}, kind) : cmoe::run_benchmark_mujoco(c, make);
    if (!mj) {
      std::fprintf(stderr, "%s\n", mj.error().message().c_str());
      return 1;
    }
    header("MuJoCo", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    std::fputs(cmoe::io::benchmark_table(mj.value()).c_str(), stdout);
    if (sim == "both") {
      auto g = cmoe::compare_benchmarks(report.value(), mj.value());
      if (!g) {
        std::fprintf(stderr, "%s\n", g.error().message().c_str());
        return 1;
      }
      std::printf("# robot by robot, harness against MuJoCo\n%-12s %8s %10s %10s %10s %14s %14s %12s\n", "terrain", "robots", "agree",
                  "both pass", "only H", "only MuJoCo", "distance H/M", "|difference|");
      for (const cmoe::BenchmarkAgreement& a : g.value())
        std::printf("%-12s %8ld %10.3f %10ld %10ld %14ld %7.2f/%-6.2f %10.2f m\n", cmoe::to_string(a.terrain),
                    static_cast<long>(a.robots), static_cast<double>(a.same_outcome) / static_cast<double>(a.robots),
                    static_cast<long>(a.both_succeeded), static_cast<long>(a.only_first), static_cast<long>(a.only_second),
                    a.mean_progress_first, a.mean_progress_second, a.mean_abs_progress_difference);
    } else {
      report = std::move(mj);
    }
  }
#endif
  if (!json_path.empty()) {
    std::ofstream f(json_path);
    nlohmann::json j = cmoe::io::benchmark_report_json(report.value());
    j["controller"] = who;
    j["simulator"] = sim == "mujoco" ? "mujoco" : "harness";
    j["harness_overrides"] = nlohmann::json::object();
    for (const auto& [n, x] : override_list) j["harness_overrides"][n] = x;
    if (handing) j["handover_seconds"] = handover;
    if (scripted) {
      j["gait_overrides"] = nlohmann::json::object();
      for (const auto& [n, x] : gait_list) j["gait_overrides"][n] = x;
    }
    if (expert)
      j["expert_labels"] = {{"label", cmoe::to_string(xc.label)},
                            {"label_bandwidth", xc.label_bandwidth},
                            {"label_smoothing", xc.label_smoothing},
                            {"label_after_delay", xc.label_after_delay}};
    f << j.dump(2) << "\n";
    if (!f) {
      std::fprintf(stderr, "%s: cannot write\n", json_path.c_str());
      return 1;
    }
  }
  return 0;
}
