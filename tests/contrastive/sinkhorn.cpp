// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/contrastive/sinkhorn.hpp"

#include "../support/approx.hpp"
#include "../support/golden.hpp"
#include "../support/hashed_weights.hpp"

#include <doctest/doctest.h>

#include <limits>

using namespace cmoe;
using namespace cmoe::test;

namespace {
// Scores of the fixture rule: the torch tensor is (B x K), ours its transpose (K x B).
template <class S>
Matrix<S> hashed_scores(const std::string& name, Index K, Index B, double scale = 1.0) {
  const std::uint64_t key = fnv1a64(name);
  Matrix<S> s(K, B);
  for (Index b = 0; b < B; ++b)
    for (Index k = 0; k < K; ++k) {
      const float v = static_cast<float>(
          2.0 * hashed_uniform(key, static_cast<std::uint64_t>(b * K + k)) - 1.0);
      s(k, b) = static_cast<S>(static_cast<double>(v) * scale);
    }
  return s;
}
}  // namespace

TEST_CASE("Sinkhorn equals the authors' function (small, float)") {
  const Json& g = golden("contrastive.json")["sinkhorn_small"];
  const Matrix<float> s = hashed_scores<float>("sinkhorn.small", 5, 7);
  Matrix<float> q(5, 7);
  auto ws = make_sinkhorn_workspace<float>(5, 7);
  const SinkhornReport r = sinkhorn<float>(s, q, ws);
  CHECK(r.iterations == 3);
  CHECK_FALSE(r.log_domain);
  CHECK(rel_error(q, as_batch<float>(g["q"])) <= 1e-5);
  CHECK(r.column_error < 1e-6);
  for (Index b = 0; b < 7; ++b) CHECK(q.col(b).sum() == doctest::Approx(1.0).epsilon(1e-6));
}

TEST_CASE("Sinkhorn at the official minibatch, B = 24576, K = 32 (float)") {
  const Json& g = golden("contrastive.json")["sinkhorn_minibatch"];
  const Index K = 32, B = 24576;
  const Matrix<float> s = hashed_scores<float>("sinkhorn.minibatch", K, B);
  Matrix<float> q(K, B);
  auto ws = make_sinkhorn_workspace<float>(K, B);
  const SinkhornReport r = sinkhorn<float>(s, q, ws);
  REQUIRE(q.allFinite());
  const auto bs = g["sample_b"].get<std::vector<Index>>();
  const auto ks = g["sample_k"].get<std::vector<Index>>();
  const auto ref = g["q_samples"].get<std::vector<double>>();
  Vector<double> mine(static_cast<Index>(bs.size())), theirs(static_cast<Index>(bs.size()));
  for (std::size_t i = 0; i < bs.size(); ++i) {
    mine(static_cast<Index>(i)) = q(ks[i], bs[i]);
    theirs(static_cast<Index>(i)) = ref[i];
  }
  CHECK(rel_error(mine, theirs) <= 1e-5);
  CHECK(rel_error(q.col(0), as_vector<float>(g["q_first"])) <= 1e-5);
  CHECK(rel_error(q.col(B - 1), as_vector<float>(g["q_last"])) <= 1e-5);
  const Vector<double> totals = q.cast<double>().rowwise().sum();
  CHECK(rel_error(totals, as_vector<double>(g["prototype_totals"])) <= 1e-5);
  // marginals: every sample sums to 1; three iterations leave the prototype totals near B/K
  CHECK(r.column_error < 1e-5);
  CHECK(r.row_error < 0.05);
}

TEST_CASE("Sinkhorn does not overflow where the authors' float function does") {
  const Json& g = golden("contrastive.json")["sinkhorn_large"];
  CHECK_FALSE(g["float32_result_is_finite"].get<bool>());  // PyTorch's float32 run overflows
  const Matrix<float> s = hashed_scores<float>("sinkhorn.large", 8, 50, 30.0);
  Matrix<float> q(8, 50);
  auto ws = make_sinkhorn_workspace<float>(8, 50);
  sinkhorn<float>(s, q, ws);
  REQUIRE(q.allFinite());
  CHECK(rel_error(q, as_batch<float>(g["q"])) <= 1e-5);  // the float64 result
}

TEST_CASE("run-to-tolerance mode converges and says so") {
  const Matrix<double> s = hashed_scores<double>("sinkhorn.tolerance", 16, 300);
  Matrix<double> q(16, 300);
  auto ws = make_sinkhorn_workspace<double>(16, 300);
  SinkhornOptions o;
  o.iterations = 500;
  o.tolerance = 1e-9;
  const SinkhornReport r = sinkhorn<double>(s, q, ws, o);
  CHECK(r.converged);
  CHECK(r.iterations > 3);
  CHECK(r.iterations < 500);
  CHECK(r.row_error <= 1e-9);
  const Vector<double> totals = q.rowwise().sum();
  CHECK((totals.array() - 300.0 / 16.0).abs().maxCoeff() < 1e-6);
  o.iterations = 2;
  const SinkhornReport short_run = sinkhorn<double>(s, q, ws, o);
  CHECK_FALSE(short_run.converged);
  CHECK(short_run.iterations == 2);
  CHECK(short_run.row_error > 1e-9);
}

TEST_CASE("the log-domain path computes the same iteration") {
  const Matrix<double> s = hashed_scores<double>("sinkhorn.log", 6, 40, 3.0);
  Matrix<double> fast(6, 40), slow(6, 40);
  auto ws = make_sinkhorn_workspace<double>(6, 40);
  sinkhorn<double>(s, fast, ws);
  SinkhornReport rep;
  CHECK(cmoe::detail::sinkhorn_log_domain<double>(s, slow, SinkhornOptions{}, ws, rep) == 3);
  CHECK(rel_error(fast, slow) <= 1e-12);
  // a sample far below every prototype's best score would underflow the linear path: the
  // log-domain path takes over and the result stays finite and balanced
  Matrix<float> extreme = hashed_scores<float>("sinkhorn.log", 6, 40).cast<float>();
  extreme.col(7).array() -= 20.0f;  // 20 / eps = 400: exp(-400) is 0 in float and in double
  Matrix<float> q(6, 40);
  auto wf = make_sinkhorn_workspace<float>(6, 40);
  const SinkhornReport r = sinkhorn<float>(extreme, q, wf);
  CHECK(r.log_domain);
  CHECK(q.allFinite());
  CHECK(r.column_error < 1e-5);
}

TEST_CASE("degenerate inputs give defined results") {
  SUBCASE("all scores equal: uniform") {
    Matrix<float> s = Matrix<float>::Constant(4, 3, 0.7f), q(4, 3);
    auto ws = make_sinkhorn_workspace<float>(4, 3);
    sinkhorn<float>(s, q, ws);
    CHECK((q.array() - 0.25f).abs().maxCoeff() < 1e-7f);
  }
  SUBCASE("one sample") {
    Matrix<float> s(3, 1), q(3, 1);
    s << 0.9f, -0.2f, 0.1f;
    auto ws = make_sinkhorn_workspace<float>(3, 1);
    const auto r = sinkhorn<float>(s, q, ws);
    CHECK(q.allFinite());
    CHECK(q.sum() == doctest::Approx(1.0f));
    // B = 1 makes every prototype's total 1/K after the row step: q = 1/K
    CHECK((q.array() - 1.0f / 3.0f).abs().maxCoeff() < 1e-6f);
    CHECK(r.row_error < 1e-6);
  }
  SUBCASE("one prototype") {
    Matrix<float> s(1, 5), q(1, 5);
    s << 0.1f, -1.f, 1.f, 0.f, 0.5f;
    auto ws = make_sinkhorn_workspace<float>(1, 5);
    sinkhorn<float>(s, q, ws);
    CHECK((q.array() - 1.0f).abs().maxCoeff() < 1e-6f);
  }
  SUBCASE("very large and very small scores") {
    Matrix<float> s(3, 4), q(3, 4);
    s << 1e30f, -1e30f, 0.f, 3e38f,  //
        -3e38f, 1e-30f, 1.f, -1.f,   //
        0.f, 0.f, 1e30f, 0.f;
    auto ws = make_sinkhorn_workspace<float>(3, 4);
    sinkhorn<float>(s, q, ws);
    CHECK(q.allFinite());
    for (Index b = 0; b < 4; ++b) CHECK(q.col(b).sum() == doctest::Approx(1.0f).epsilon(1e-5));
  }
  SUBCASE("NaN and Inf: uniform output and a report that says so") {
    Matrix<float> s = Matrix<float>::Zero(3, 2), q(3, 2);
    s(1, 1) = std::numeric_limits<float>::quiet_NaN();
    auto ws = make_sinkhorn_workspace<float>(3, 2);
    SinkhornReport r = sinkhorn<float>(s, q, ws);
    CHECK_FALSE(r.finite_input);
    CHECK((q.array() - 1.0f / 3.0f).abs().maxCoeff() == 0.0f);
    s(1, 1) = std::numeric_limits<float>::infinity();
    r = sinkhorn<float>(s, q, ws);
    CHECK_FALSE(r.finite_input);
    CHECK(q.allFinite());
  }
  SinkhornOptions bad;
  bad.epsilon = 0;
  CHECK(validate(bad).error().path == "epsilon");
}
