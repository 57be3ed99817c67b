// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/rl/ppo.hpp"

#include "../support/approx.hpp"
#include "../support/finite_diff.hpp"
#include "../support/golden.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <limits>

using namespace cmoe;
using namespace cmoe::test;

namespace {
Matrix<double> row_of(const Json& t) { return as_vector<double>(t).transpose(); }
}  // namespace

TEST_CASE("surrogate and value losses and their gradients match autograd") {
  const Json& g = golden("ppo.json")["losses"];
  const double clip = g["clip"];
  const Index B = g["B"];
  const Matrix<double> logp = row_of(g["log_prob"]), old = row_of(g["old_log_prob"]),
                       adv = row_of(g["advantages"]), v = row_of(g["values"]),
                       old_v = row_of(g["old_values"]), ret = row_of(g["returns"]);
  Matrix<double> d(1, B);
  MatrixRef<double> dref = d;
  const SurrogateLoss s = surrogate_loss<double>(logp, old, adv, clip, &dref);
  CHECK(s.loss == doctest::Approx(g["surrogate"].get<double>()).epsilon(1e-12));
  CHECK(s.clip_fraction == doctest::Approx(g["clip_fraction"].get<double>()));
  CHECK(rel_error(d, row_of(g["d_log_prob"])) <= 1e-12);
  // the case holds ratios inside and outside the clip range
  CHECK(s.clip_fraction > 0.0);
  CHECK(s.clip_fraction < 1.0);
  for (bool clipped : {true, false}) {
    INFO(std::string(clipped ? "clipped" : "plain"));
    const std::string key = clipped ? "clipped" : "plain";
    const double L = value_loss<double>(v, old_v, ret, clip, clipped, &dref);
    CHECK(L == doctest::Approx(g["value_" + key].get<double>()).epsilon(1e-12));
    CHECK(rel_error(d, row_of(g["d_value_" + key])) <= 1e-12);
  }
}

TEST_CASE("surrogate and value gradients equal finite differences away from the kinks") {
  Rng rng(3);
  const Index B = 9;
  Matrix<double> logp(1, B), old(1, B), adv(1, B), v(1, B), old_v(1, B), ret(1, B), d(1, B);
  fill_normal(rng, old);
  fill_normal(rng, adv);
  fill_normal(rng, old_v);
  fill_normal(rng, ret);
  for (Index j = 0; j < B; ++j) {
    // log-ratios and value changes kept off the clip boundaries (+-0.2) by at least 0.02
    const double lr = (j % 3 == 0 ? 0.05 : (j % 3 == 1 ? 0.4 : -0.5)) + 0.01 * rng.uniform();
    logp(0, j) = old(0, j) + lr;
    v(0, j) = old_v(0, j) + (j % 2 == 0 ? 0.1 : -0.45);
  }
  MatrixRef<double> dref = d;
  surrogate_loss<double>(logp, old, adv, 0.2, &dref);
  auto fs = [&] { return surrogate_loss<double>(logp, old, adv, 0.2).loss; };
  CHECK(rel_error(d, numeric_gradient(fs, logp)) <= 1e-7);
  for (bool clipped : {true, false}) {
    value_loss<double>(v, old_v, ret, 0.2, clipped, &dref);
    auto fv = [&] { return value_loss<double>(v, old_v, ret, 0.2, clipped); };
    CHECK(rel_error(d, numeric_gradient(fv, v)) <= 1e-7);
  }
}

TEST_CASE("KL-adaptive learning rate follows rsl_rl's rule") {
  PpoConfig c;
  CHECK(adapt_learning_rate(1e-3, 0.03, c) == doctest::Approx(1e-3 / 1.5));   // > 2 KL*
  CHECK(adapt_learning_rate(1e-3, 0.004, c) == doctest::Approx(1.5e-3));      // < KL* / 2
  CHECK(adapt_learning_rate(1e-3, 0.01, c) == 1e-3);                          // in between
  CHECK(adapt_learning_rate(1e-3, 0.0, c) == 1e-3);                           // KL = 0: kept
  CHECK(adapt_learning_rate(1e-3, 0.02, c) == 1e-3);                          // on 2 KL*
  CHECK(adapt_learning_rate(1.2e-5, 1.0, c) == 1e-5);                         // floor
  CHECK(adapt_learning_rate(9e-3, 1e-4, c) == 1e-2);                          // ceiling
  CHECK(adapt_learning_rate(1e-3, std::numeric_limits<double>::quiet_NaN(), c) == 1e-3);
  c.schedule = LrSchedule::Fixed;
  CHECK(adapt_learning_rate(1e-3, 1.0, c) == 1e-3);
}

TEST_CASE("PpoConfig validation names the bad field") {
  CHECK(validate(official_ppo_config()).ok());
  auto expect_bad = [](PpoConfig c, const char* field) {
    const Status s = validate(c);
    REQUIRE_FALSE(s.ok());
    CHECK(s.error().message().find(field) != std::string::npos);
  };
  PpoConfig c;
  c.n_minibatches = 0;
  expect_bad(c, "n_minibatches");
  c = {};
  c.clip = std::numeric_limits<double>::quiet_NaN();
  expect_bad(c, "clip");
  c = {};
  c.gamma = 1.5;
  expect_bad(c, "gamma");
  c = {};
  c.lr_max = 1e-6;
  expect_bad(c, "lr_max");
  c = {};
  c.entropy_coef = -1;
  expect_bad(c, "entropy_coef");
  c = {};
  c.adam.beta1 = 1.0;
  expect_bad(c, "beta1");
}
