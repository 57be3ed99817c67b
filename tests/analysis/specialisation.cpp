// SPDX-License-Identifier: BSD-3-Clause
// The specialisation metrics against scikit-learn and SciPy (tests/golden/analysis.json, from
// tools/golden/make_analysis_golden.py) on synthetic gates whose answer is known: gates
// clustered by label, near uniform, one expert for every label; and what tells them apart.

#include "cmoe/analysis/specialisation.hpp"
#include "../support/golden.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

using namespace cmoe;

namespace {
GateLog log_of(const test::Json& c) {
  GateLog g;
  g.n_experts = c.at("n_experts").get<Index>();
  const int L = c.at("n_labels").get<int>();
  for (int l = 0; l < L; ++l) g.label_names.push_back("label" + std::to_string(l));
  const std::vector<int> labels = c.at("labels").get<std::vector<int>>();
  const std::vector<double> w = c.at("weights").get<std::vector<double>>();
  std::vector<float> wf(w.begin(), w.end());
  for (std::size_t s = 0; s < labels.size(); ++s)
    g.add(labels[s], static_cast<Index>(s), 0.02 * static_cast<double>(s), 0.0, 0.0, &wf[s * static_cast<std::size_t>(g.n_experts)]);
  return g;
}

const test::Json& fixture(const std::string& name) {
  for (const test::Json& c : test::golden("analysis.json").at("cases"))
    if (c.at("name").get<std::string>() == name) return c;
  throw std::runtime_error("no case " + name);
}

SpecialisationReport report_of(const std::string& name) {
  Result<SpecialisationReport> r = specialisation(log_of(fixture(name)));
  REQUIRE_MESSAGE(r, (r ? std::string() : r.error().message()));
  return r.value();
}
}  // namespace

TEST_CASE("specialisation metrics equal scikit-learn's and SciPy's") {
  for (const char* name : {"clustered", "uniform", "shared", "small"}) {
    CAPTURE(name);
    const test::Json& c = fixture(name);
    const SpecialisationReport r = report_of(name);
    CHECK(r.silhouette == doctest::Approx(c.at("silhouette").get<double>()).epsilon(1e-9));
    CHECK(r.nmi == doctest::Approx(c.at("nmi").get<double>()).epsilon(1e-9).scale(1.0));
    const auto& means = c.at("label_mean");
    REQUIRE(r.labels.size() == means.size());
    for (std::size_t l = 0; l < r.labels.size(); ++l) {
      for (Index e = 0; e < r.n_experts; ++e)
        CHECK(r.labels[l].mean(e) == doctest::Approx(means[l][static_cast<std::size_t>(e)].get<double>()).epsilon(1e-12));
      CHECK(r.labels[l].mean_entropy == doctest::Approx(c.at("mean_entropy")[l].get<double>()).epsilon(1e-9));
      CHECK(r.labels[l].entropy_of_mean == doctest::Approx(c.at("entropy_of_mean")[l].get<double>()).epsilon(1e-9));
      for (std::size_t m = 0; m < r.labels.size(); ++m)
        CHECK(r.js(static_cast<Index>(l), static_cast<Index>(m)) ==
              doctest::Approx(c.at("js")[l][m].get<double>()).epsilon(1e-9).scale(1e-12));
    }
  }
}

TEST_CASE("specialisation metrics tell gates clustered by terrain from near-uniform and shared ones") {
  const SpecialisationReport clustered = report_of("clustered"), uniform = report_of("uniform"), shared = report_of("shared");
  // clustered: the silhouette high, the expert tells the label, the labels' means far apart,
  // each label's gate concentrated on its own expert
  CHECK(clustered.silhouette > 0.8);
  CHECK(clustered.nmi > 0.95);
  CHECK(clustered.mean_js > 0.5);
  for (std::size_t l = 0; l < clustered.labels.size(); ++l) {
    CHECK(clustered.labels[l].dominant == static_cast<Index>(l));
    CHECK(clustered.labels[l].mean_entropy < 0.4);
  }
  // near uniform: no structure, every gate spread out
  CHECK(std::abs(uniform.silhouette) < 0.1);
  CHECK(uniform.nmi < 0.1);
  CHECK(uniform.mean_js < 0.01);
  CHECK(uniform.mean_entropy > 0.95);
  // one expert for everything: concentrated gates (low entropy) but nothing to tell the
  // terrains apart (the entropy alone does not show specialisation; NMI and JS do)
  CHECK(shared.mean_entropy < 0.4);
  CHECK(shared.nmi < 0.1);
  CHECK(shared.mean_js < 0.01);
  CHECK(std::abs(shared.silhouette) < 0.1);
}

TEST_CASE("specialisation metrics: hand-computed cases") {
  // two points per cluster at distance 1 within, clusters 10 apart: a = 1, b = mean of
  // {10, sqrt(101)}, s = 1 - a / b for every sample
  Matrix<double> X(2, 4);
  X << 0, 0, 10, 10,  //
      0, 1, 0, 1;
  const double b = 0.5 * (10.0 + std::sqrt(101.0));
  CHECK(silhouette_score(X, {0, 0, 1, 1}) == doctest::Approx(1.0 - 1.0 / b).epsilon(1e-12));
  CHECK(std::isnan(silhouette_score(X, {0, 0, 0, 0})));  // one cluster
  CHECK(std::isnan(silhouette_score(X, {0, 1, 2, 3})));  // as many clusters as samples
  CHECK(std::isnan(silhouette_score(X, {0, 1})));        // wrong length
  // NMI: identical labellings 1 (whatever the names), independent ones 0
  CHECK(normalized_mutual_information({0, 0, 1, 1}, {1, 1, 0, 0}) == doctest::Approx(1.0));
  CHECK(normalized_mutual_information({0, 0, 1, 1}, {0, 1, 0, 1}) == doctest::Approx(0.0));
  CHECK(normalized_mutual_information({2, 2, 2}, {0, 0, 0}) == 1.0);
  CHECK(std::isnan(normalized_mutual_information({0, 1}, {0})));
  // JS: 1 for disjoint supports, 0 for equal, symmetric
  Vector<double> p(3), q(3);
  p << 1, 0, 0;
  q << 0, 0.5, 0.5;
  CHECK(jensen_shannon(p, q) == doctest::Approx(1.0));
  CHECK(jensen_shannon(p, p) == doctest::Approx(0.0));
  q << 0.2, 0.3, 0.5;
  CHECK(jensen_shannon(p, q) == doctest::Approx(jensen_shannon(q, p)).epsilon(1e-14));
  // entropy: ln N for uniform weights (unnormalised here), 0 for one
  Vector<double> u = Vector<double>::Constant(4, 0.7);
  CHECK(entropy(u) == doctest::Approx(std::log(4.0)));
  CHECK(entropy(p) == 0.0);
}

TEST_CASE("specialisation: a large log uses an even subsample per label for the silhouette") {
  GateLog g = log_of(fixture("clustered"));  // 240 samples
  SpecialisationConfig c;
  c.max_silhouette_samples = 100;
  Result<SpecialisationReport> r = specialisation(g, c);
  REQUIRE(r);
  CHECK(r.value().silhouette_samples <= 100);
  CHECK(r.value().silhouette_samples >= 96);  // 25 of each label's 60, give or take rounding
  CHECK(r.value().silhouette == doctest::Approx(report_of("clustered").silhouette).epsilon(0.05));
  // everything but the silhouette is over all samples
  CHECK(r.value().nmi == report_of("clustered").nmi);
}

TEST_CASE("specialisation: inconsistent logs are refused with the field named") {
  GateLog g = log_of(fixture("small"));
  auto refused = [](const GateLog& bad, const char* field) {
    Result<SpecialisationReport> r = specialisation(bad);
    REQUIRE_FALSE(r);
    CHECK_MESSAGE(r.error().message().find(field) != std::string::npos, r.error().message());
  };
  GateLog a = g;
  a.weights.pop_back();
  refused(a, "weights");
  GateLog b = g;
  b.label[3] = 7;
  refused(b, "label[3]");
  GateLog c = g;
  c.weights[5] = std::nanf("");
  refused(c, "weights[5]");
  GateLog d = g;
  d.time.pop_back();
  refused(d, "time");
  GateLog e;
  e.n_experts = 3;
  refused(e, "samples");
  GateLog f = g;
  f.n_experts = 0;
  refused(f, "n_experts");
  SpecialisationConfig tiny;
  tiny.max_silhouette_samples = 1;
  CHECK_FALSE(specialisation(g, tiny));
}
