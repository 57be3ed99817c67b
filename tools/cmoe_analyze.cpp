// SPDX-License-Identifier: BSD-3-Clause
// cmoe_analyze: how specialised a mixture policy's experts are, on the kinematic harness.
//   1. the benchmark's terrains with the gate activations recorded per policy step: per terrain
//      the mean activation, its entropy and dominant expert; the silhouette, normalised mutual
//      information and Jensen-Shannon divergence between terrains (analysis/specialisation.hpp)
//   2. the paper's mixed course (three hurdles, a 15 degree slope, ten steps down, three gaps):
//      the activations along it, labelled by the segment under the robot
//   3. the expert ablation: the benchmark again with each expert removed in turn
// Writes OUT/gates_terrains.csv, OUT/gates_course.csv and OUT/analysis.json for
// tools/plot_analysis.py, and prints the tables.
//
//   cmoe_analyze (MODEL | --untrained cmoe|vanilla_moe|base) [--init-seed S] [--out DIR]
//                [--every K] [--no-course] [--no-ablation] [--renormalize]
//                [--robots N] [--difficulty D] [--terrains a,b,..] [--seconds S] [--speed V]
//                [--variants K] [--threads T] [--seed S] [--tilt-limit RAD] [--action-delay N] [--no-noise]
//                [--randomization]
// (--untrained: a freshly initialised policy of the authors' sizes, the baseline of the metrics)

#include "cmoe/analysis.hpp"
#include "cmoe/io.hpp"
#include "cmoe/sim.hpp"
#include "tool_bench_args.hpp"

#include <nlohmann/json.hpp>

#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

namespace {

int usage() {
  std::fprintf(stderr,
               "usage: cmoe_analyze (MODEL | --untrained cmoe|vanilla_moe|base) [--init-seed S] [--out DIR]\n"
               "         [--every K] [--no-course] [--no-ablation] [--renormalize]\n"
               "         [--robots N] [--difficulty D] [--terrains a,b,..] [--seconds S] [--speed V]\n"
               "         [--variants K] [--threads T] [--seed S] [--tilt-limit RAD] [--action-delay N] [--no-noise]\n"
               "         [--randomization]\n");
  return 2;
}

nlohmann::json report_json(const cmoe::SpecialisationReport& r) {
  nlohmann::json labels = nlohmann::json::array();
  for (const cmoe::LabelActivation& a : r.labels) {
    std::vector<double> mean(a.mean.data(), a.mean.data() + a.mean.size());
    labels.push_back({{"label", a.name},
                      {"samples", a.samples},
                      {"mean", mean},
                      {"mean_entropy", a.mean_entropy},
                      {"entropy_of_mean", a.entropy_of_mean},
                      {"dominant", a.dominant}});
  }
  nlohmann::json js = nlohmann::json::array();
  for (cmoe::Index i = 0; i < r.js.rows(); ++i) {
    std::vector<double> row(static_cast<std::size_t>(r.js.cols()));
    for (cmoe::Index j = 0; j < r.js.cols(); ++j) row[static_cast<std::size_t>(j)] = r.js(i, j);
    js.push_back(row);
  }
  return {{"n_experts", r.n_experts},   {"samples", r.samples},
          {"labels", labels},           {"silhouette", r.silhouette},
          {"silhouette_samples", r.silhouette_samples}, {"nmi", r.nmi},
          {"js", js},                   {"mean_js", r.mean_js},
          {"mean_entropy", r.mean_entropy}};
}

void print_report(const char* what, const cmoe::SpecialisationReport& r) {
  std::printf("# %s: %ld samples, %ld experts\n%-12s %8s %9s %8s  %s\n", what, static_cast<long>(r.samples),
              static_cast<long>(r.n_experts), "label", "dominant", "entropy", "H(mean)", "mean activation");
  for (const cmoe::LabelActivation& a : r.labels) {
    std::printf("%-12s %8ld %9.3f %8.3f  [", a.name.c_str(), static_cast<long>(a.dominant), a.mean_entropy, a.entropy_of_mean);
    for (cmoe::Index e = 0; e < a.mean.size(); ++e) std::printf("%s%.3f", e ? " " : "", a.mean(e));
    std::printf("]\n");
  }
  std::printf("silhouette %.3f (%ld samples), NMI %.3f, mean Jensen-Shannon %.3f, mean entropy %.3f\n", r.silhouette,
              static_cast<long>(r.silhouette_samples), r.nmi, r.mean_js, r.mean_entropy);
}

bool write_csv(const std::string& path, const cmoe::GateLog& g) {
  std::ofstream f(path);
  const cmoe::Status s = cmoe::write_gate_log_csv(g, f);
  if (!s || !f) {
    std::fprintf(stderr, "%s: %s\n", path.c_str(), s ? "cannot write" : s.message().c_str());
    return false;
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  cmoe::BenchmarkConfig c;
  c.robots = 100;
  std::string model_path, untrained, out = ".";
  double init_seed = 1, every = 1;
  bool course = true, ablation = true, renormalize = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    bool bad = false;
    if (cmoe_tools::parse_benchmark_option(argc, argv, i, c, bad)) {
      if (bad) return a == "--terrains" ? 2 : usage();
    } else if (a == "--untrained" && i + 1 < argc) {
      untrained = argv[++i];
    } else if (a == "--init-seed" && i + 1 < argc && cmoe_tools::parse_number(argv[i + 1], init_seed)) {
      ++i;
    } else if (a == "--every" && i + 1 < argc && cmoe_tools::parse_number(argv[i + 1], every) && every >= 1) {
      ++i;
    } else if (a == "--out" && i + 1 < argc) {
      out = argv[++i];
    } else if (a == "--no-course") {
      course = false;
    } else if (a == "--no-ablation") {
      ablation = false;
    } else if (a == "--renormalize") {
      renormalize = true;
    } else if (a == "-h" || a == "--help") {
      usage();
      return 0;
    } else if (!a.empty() && a[0] != '-' && model_path.empty()) {
      model_path = a;
    } else {
      return usage();
    }
  }
  if (model_path.empty() == untrained.empty()) return usage();
  if (const cmoe::Status s = cmoe::validate(c); !s) {
    std::fprintf(stderr, "%s\n", s.message().c_str());
    return 2;
  }
  if (!cmoe_tools::make_out_dir(out)) return 1;
  cmoe::ActorCritic<float> model;
  std::string who = model_path;
  if (!model_path.empty()) {
    if (!cmoe_tools::load_harness_model(model_path, model)) return 1;
  } else {
    cmoe::PolicyVariant v;
    if (!cmoe::policy_variant_from_string(untrained, v)) {
      std::fprintf(stderr, "--untrained: unknown variant '%s' (cmoe, vanilla_moe, base)\n", untrained.c_str());
      return 2;
    }
    cmoe::Rng rng(static_cast<std::uint64_t>(init_seed));
    model = cmoe::make_actor_critic<float>(cmoe::official_config(v), rng);
    who = "untrained " + untrained + " (seed " + std::to_string(static_cast<long>(init_seed)) + ")";
  }
  const cmoe::Index N = model.n_experts(), batch = (c.robots + c.threads - 1) / c.threads;
  const cmoe::Index k = static_cast<cmoe::Index>(every);
  nlohmann::json doc = {{"model", who}, {"config", cmoe::io::benchmark_config_json(c)}, {"every", k}};

  // 1. the terrains
  cmoe::GateRecorder rec(N, c.threads, cmoe::terrain_labels(c), cmoe::label_by_terrain(), k);
  auto make = [&](cmoe::Index t) { return cmoe::model_controller(model, batch, {}, rec.gates(t)); };
  cmoe::Result<cmoe::BenchmarkReport> bench = cmoe::run_benchmark(c, make, {}, rec.observer());
  if (!bench) {
    std::fprintf(stderr, "%s\n", bench.error().message().c_str());
    return 1;
  }
  std::printf("# %s on the kinematic harness: %ld robots per terrain, difficulty %.2f, %.0f s\n", who.c_str(),
              static_cast<long>(c.robots), c.difficulty, c.seconds);
  std::fputs(cmoe::io::benchmark_table(bench.value()).c_str(), stdout);
  const cmoe::GateLog terrains = rec.log();
  cmoe::Result<cmoe::SpecialisationReport> spec = cmoe::specialisation(terrains);
  if (!spec) {
    std::fprintf(stderr, "terrains: %s\n", spec.error().message().c_str());
    return 1;
  }
  print_report("gate activations by terrain", spec.value());
  if (!write_csv(out + "/gates_terrains.csv", terrains)) return 1;
  doc["benchmark"] = cmoe::io::benchmark_report_json(bench.value());
  doc["terrains"] = report_json(spec.value());

  // 2. the paper's mixed course
  if (course) {
    cmoe::BenchmarkConfig cc = c;
    cc.seconds = std::max(c.seconds, 40.0);  // 27 m at 0.8 m/s
    std::vector<double> starts;
    {
      cmoe::Rng probe(1);
      (void)cmoe::make_course(cmoe::paper_mixed_course(), probe, &starts);
    }
    cmoe::GateRecorder crec(N, cc.threads, cmoe::paper_course_labels(), cmoe::label_by_segment(starts), k);
    auto cmake = [&](cmoe::Index t) { return cmoe::model_controller(model, batch, {}, crec.gates(t)); };
    cmoe::Result<cmoe::CourseRun> run = cmoe::run_course(cc, cmoe::paper_mixed_course(), cmake, {}, crec.observer());
    if (!run) {
      std::fprintf(stderr, "course: %s\n", run.error().message().c_str());
      return 1;
    }
    const cmoe::GateLog g = crec.log();
    std::printf("# the mixed course (hurdles from x = %.1f, slope %.1f, stairs down %.1f, gaps %.1f m): SR %.3f, distance %.2f m\n",
                starts[0], starts[1], starts[2], starts[3], run.value().result.success_rate, run.value().result.mean_distance);
    cmoe::Result<cmoe::SpecialisationReport> cs = cmoe::specialisation(g);
    if (cs) print_report("gate activations by course segment", cs.value());
    if (!write_csv(out + "/gates_course.csv", g)) return 1;
    doc["course"] = {{"segment_x", starts},
                     {"labels", cmoe::paper_course_labels()},
                     {"success_rate", run.value().result.success_rate},
                     {"mean_distance", run.value().result.mean_distance}};
    if (cs) doc["course"]["specialisation"] = report_json(cs.value());
  }

  // 3. the expert ablation
  if (ablation && model.config.has_gate()) {
    std::printf("# expert ablation: success rate with expert i removed%s\n%-12s %8s", renormalize ? " (weights renormalised)" : "",
                "terrain", "none");
    for (cmoe::Index e = 0; e < N; ++e) std::printf(" %8s", ("-e" + std::to_string(e)).c_str());
    std::printf("\n");
    std::vector<cmoe::BenchmarkReport> cut;
    for (cmoe::Index e = 0; e < N; ++e) {
      cmoe::ExpertAblation ab;
      ab.drop = e;
      ab.renormalize = renormalize;
      auto amake = [&](cmoe::Index) { return cmoe::model_controller(model, batch, ab); };
      cmoe::Result<cmoe::BenchmarkReport> r = cmoe::run_benchmark(c, amake);
      if (!r) {
        std::fprintf(stderr, "%s\n", r.error().message().c_str());
        return 1;
      }
      cut.push_back(std::move(r).value());
    }
    nlohmann::json rows = nlohmann::json::array();
    for (std::size_t t = 0; t < c.terrains.size(); ++t) {
      const cmoe::TerrainResult& base = bench.value().terrains[t];
      std::printf("%-12s %8.3f", base.name.c_str(), base.success_rate);
      std::vector<double> sr, dist;
      for (const cmoe::BenchmarkReport& r : cut) {
        std::printf(" %8.3f", r.terrains[t].success_rate);
        sr.push_back(r.terrains[t].success_rate);
        dist.push_back(r.terrains[t].mean_distance);
      }
      std::printf("\n");
      rows.push_back({{"terrain", base.name},
                      {"success_rate", base.success_rate},
                      {"mean_distance", base.mean_distance},
                      {"ablated_success_rate", sr},
                      {"ablated_mean_distance", dist}});
    }
    doc["ablation"] = {{"renormalize", renormalize}, {"terrains", rows}};
  }
  std::ofstream f(out + "/analysis.json");
  f << doc.dump(1) << "\n";
  if (!f) {
    std::fprintf(stderr, "%s/analysis.json: cannot write\n", out.c_str());
    return 1;
  }
  return 0;
}
