// SPDX-License-Identifier: BSD-3-Clause
// Gate activations recorded during a benchmark: one sample per robot and policy step with its
// label, position and time, the same whatever the thread count; the ablated expert's weight
// zero; a course's samples labelled by the segment under the robot; the CSV the plots read.

#include "cmoe/analysis/gate_recording.hpp"
#include "cmoe/sim/benchmark.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

using namespace cmoe;

namespace {
const ActorCritic<float>& untrained(PolicyVariant v) {
  static ActorCritic<float> models[3];
  static bool made[3] = {false, false, false};
  const int k = static_cast<int>(v);
  if (!made[k]) {
    Rng rng(5 + static_cast<std::uint64_t>(k));
    models[k] = make_actor_critic<float>(official_config(v), rng);
    made[k] = true;
  }
  return models[k];
}

BenchmarkConfig small_run(Index threads) {
  BenchmarkConfig c;
  c.terrains = {TerrainType::Flat, TerrainType::StairsUp};
  c.robots = 3;
  c.runway_variants = 2;
  c.seconds = 0.6;
  c.threads = threads;
  return c;
}

GateLog record(const ActorCritic<float>& m, const BenchmarkConfig& c, const ExpertAblation& ablation = {}, Index every = 1,
               BenchmarkReport* report = nullptr) {
  GateRecorder rec(m.n_experts(), c.threads, terrain_labels(c), label_by_terrain(), every);
  auto make = [&](Index t) { return model_controller(m, c.robots, ablation, rec.gates(t)); };
  Result<BenchmarkReport> r = run_benchmark(c, make, {}, rec.observer());
  REQUIRE(r);
  if (report) *report = r.value();
  return rec.log();
}
}  // namespace

TEST_CASE("gate recording: a sample per robot and policy step, labelled, the same on any thread count") {
  const ActorCritic<float>& m = untrained(PolicyVariant::CMoE);
  BenchmarkReport rep;
  const GateLog g1 = record(m, small_run(1), {}, 1, &rep);
  const GateLog g2 = record(m, small_run(2));
  REQUIRE(validate(g1));
  CHECK(g1.n_experts == m.n_experts());
  CHECK(g1.label_names == std::vector<std::string>{"flat", "stairs_up"});
  // every robot's every step: its episode's length in policy steps
  Index expected = 0;
  for (const TerrainResult& t : rep.terrains)
    for (const EpisodeRecord& e : t.episodes) expected += static_cast<Index>(std::lround(e.seconds / 0.02));
  CHECK(g1.size() == expected);
  CHECK(g1.size() > 0);
  for (Index s = 0; s < g1.size(); ++s) {
    const auto w = g1.matrix().col(s);
    CHECK(w.sum() == doctest::Approx(1.0).epsilon(1e-5));  // softmax weights
    CHECK((w.array() > 0).all());
  }
  // in (terrain, robot, time) order: the first samples are flat's robot 0 from t = 0.02 s
  CHECK(g1.label.front() == 0);
  CHECK(g1.robot.front() == 0);
  CHECK(g1.time.front() == doctest::Approx(0.02));
  CHECK(g1.label.back() == 1);
  CHECK(g1.x.front() == doctest::Approx(small_run(1).spawn_x).epsilon(0.05));
  // the same samples with two threads (batches of 2 + 1 columns instead of 3: Eigen's products
  // round differently by the last bits, so the walks agree closely, not bit for bit)
  REQUIRE(g2.size() == g1.size());
  CHECK(g2.label == g1.label);
  CHECK(g2.robot == g1.robot);
  CHECK(g2.time == g1.time);
  double dx = 0, dw = 0;
  for (std::size_t i = 0; i < g1.x.size(); ++i) dx = std::max(dx, std::abs(g2.x[i] - g1.x[i]));
  for (std::size_t i = 0; i < g1.weights.size(); ++i) dw = std::max(dw, static_cast<double>(std::abs(g2.weights[i] - g1.weights[i])));
  CHECK(dx < 1e-5);
  CHECK(dw < 1e-5);
  // every 5th step
  const GateLog g5 = record(m, small_run(1), {}, 5);
  CHECK(g5.size() >= g1.size() / 5 - 6);
  CHECK(g5.size() <= g1.size() / 5 + 6);
}

TEST_CASE("gate recording: the ablated expert's weight is zero, the others' unchanged at the first step") {
  const ActorCritic<float>& m = untrained(PolicyVariant::VanillaMoE);
  BenchmarkConfig c = small_run(1);
  c.terrains = {TerrainType::Flat};
  c.seconds = 0.1;
  const GateLog full = record(m, c);
  ExpertAblation a;
  a.drop = 2;
  const GateLog cut = record(m, c, a);
  REQUIRE(cut.size() > 0);
  for (Index s = 0; s < cut.size(); ++s) CHECK(cut.matrix()(2, s) == 0.0f);
  // the first sample of robot 0: the same observation, so the same gate but for expert 2
  for (Index e = 0; e < m.n_experts(); ++e)
    if (e != 2) CHECK(cut.matrix()(e, 0) == full.matrix()(e, 0));
  CHECK(full.matrix()(2, 0) > 0.0f);
}

TEST_CASE("gate recording on the paper's mixed course: samples labelled by the segment under the robot") {
  const ActorCritic<float>& m = untrained(PolicyVariant::CMoE);
  BenchmarkConfig c = small_run(1);
  c.seconds = 0.4;
  c.runway_variants = 1;
  std::vector<double> starts;
  {
    Rng probe(3);
    (void)make_course(paper_mixed_course(), probe, &starts);
  }
  GateRecorder rec(m.n_experts(), 1, paper_course_labels(), label_by_segment(starts));
  auto make = [&](Index t) { return model_controller(m, c.robots, {}, rec.gates(t)); };
  Result<CourseRun> run = run_course(c, paper_mixed_course(), make, {}, rec.observer());
  REQUIRE(run);
  CHECK(run.value().result.name == "course");
  CHECK(run.value().segment_x == starts);
  REQUIRE(starts.size() == 4);
  CHECK(starts[1] == doctest::Approx(7.0));
  CHECK(run.value().segment_at(7.5) == 1);
  CHECK(run.value().segment_at(100) == 3);
  CHECK(run.value().segment_at(0.5) == 0);
  const GateLog g = rec.log();
  REQUIRE(g.size() > 0);
  for (Index s = 0; s < g.size(); ++s) CHECK(g.label[static_cast<std::size_t>(s)] == run.value().segment_at(g.x[static_cast<std::size_t>(s)]));
  // bad courses are refused
  CHECK_FALSE(run_course(c, {}, make));
  std::vector<CourseSegment> bad = paper_mixed_course();
  bad[1].length = 0.5;
  Result<CourseRun> r = run_course(c, bad, make);
  REQUIRE_FALSE(r);
  CHECK(r.error().message().find("segments[1].length") != std::string::npos);
}

TEST_CASE("gate recording: the CSV holds a header and a line per sample") {
  const ActorCritic<float>& m = untrained(PolicyVariant::CMoE);
  BenchmarkConfig c = small_run(1);
  c.terrains = {TerrainType::Gap};
  c.seconds = 0.1;
  const GateLog g = record(m, c);
  std::ostringstream out;
  REQUIRE(write_gate_log_csv(g, out));
  std::istringstream in(out.str());
  std::string line;
  std::getline(in, line);
  std::string header = "label,robot,time,x,y";
  for (Index e = 0; e < g.n_experts; ++e) header += ",w" + std::to_string(e);
  CHECK(line == header);
  Index n = 0;
  while (std::getline(in, line)) {
    CHECK(line.rfind("gap,", 0) == 0);
    ++n;
  }
  CHECK(n == g.size());
  GateLog bad = g;
  bad.label[0] = 9;
  std::ostringstream o2;
  CHECK_FALSE(write_gate_log_csv(bad, o2));
}
