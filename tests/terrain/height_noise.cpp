// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/terrain/height_noise.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <vector>

using namespace cmoe;

namespace {
Vector<float> step_map(Index rows, Index cols) {  // 0 for x < 5, 0.2 m beyond
  Vector<float> m(rows * cols);
  for (Index i = 0; i < rows; ++i)
    for (Index j = 0; j < cols; ++j) m(i * cols + j) = i < 5 ? 0.0f : 0.2f;
  return m;
}
}  // namespace

TEST_CASE("salt and pepper: the paper's formula replaces 2p of the points, inside its ranges") {
  HeightNoiseConfig c;
  c.salt_pepper_probability = 0.05;
  Rng rng(7);
  const Index rows = 11, cols = 7, trials = 2000;
  Index replaced = 0, up = 0, down = 0;
  for (Index t = 0; t < trials; ++t) {
    Vector<float> m = step_map(rows, cols);
    const Vector<float> clean = m;
    replaced += apply_salt_pepper(m, rows, cols, c, 1.0, rng);
    for (Index i = 0; i < m.size(); ++i) {
      if (m(i) == clean(i)) continue;
      // M = 0.2, m = 0: up in [0.2, 0.4], down in [-0.2, 0]
      if (m(i) >= 0.2f) {
        CHECK(m(i) <= 0.4f + 1e-6f);
        ++up;
      } else {
        CHECK(m(i) >= -0.2f - 1e-6f);
        CHECK(m(i) <= 0.0f);
        ++down;
      }
    }
  }
  const double n = double(trials * rows * cols), p = 2 * 0.05;
  const double sd = std::sqrt(n * p * (1 - p));
  CHECK(std::abs(double(replaced) - n * p) < 4 * sd);  // binomial, 4 sigma
  CHECK(std::abs(double(up) - double(down)) < 4 * std::sqrt(n * 0.05));
}

TEST_CASE("salt and pepper: the authors' fixed count, and flat ground with a minimum spread") {
  HeightNoiseConfig c = authors_height_noise();
  Rng rng(3);
  Vector<float> m = step_map(11, 7);
  const Vector<float> clean = m;
  CHECK(apply_salt_pepper(m, 11, 7, c, 0.0, rng) == 8);
  Index changed = 0;
  for (Index i = 0; i < m.size(); ++i) changed += m(i) != clean(i);
  CHECK(changed == 8);
  // flat ground: the paper's formula has nothing to draw from; a minimum spread disturbs it
  c.salt_pepper = SaltPepperMode::Probability;
  c.salt_pepper_probability = 0.5;
  Vector<float> flat = Vector<float>::Zero(77);
  apply_salt_pepper(flat, 11, 7, c, 1.0, rng);
  CHECK(flat.isZero());
  c.min_spread = 0.1;
  apply_salt_pepper(flat, 11, 7, c, 1.0, rng);
  CHECK_FALSE(flat.isZero());
  CHECK(flat.cwiseAbs().maxCoeff() <= 0.1f + 1e-6f);
}

TEST_CASE("salt and pepper, fixed count: every point is as likely, up and down n each, on small and large maps") {
  for (Index count : {4, 20}) {  // 2n = 8 of 77 (drawn point by point); 40 of 77 (shuffled)
    HeightNoiseConfig c = authors_height_noise();
    c.salt_pepper_count = count;
    Rng rng(11);
    const int trials = 20000;
    std::vector<int> hits(77, 0);
    for (int t = 0; t < trials; ++t) {
      Vector<float> m = step_map(11, 7);
      const Vector<float> clean = m;
      REQUIRE(apply_salt_pepper(m, 11, 7, c, 0.0, rng) == 2 * count);
      Index up = 0, down = 0;
      for (Index i = 0; i < m.size(); ++i) {
        if (m(i) > clean(i)) ++up, ++hits[static_cast<std::size_t>(i)];
        if (m(i) < clean(i)) ++down, ++hits[static_cast<std::size_t>(i)];
      }
      REQUIRE(up == count);
      REQUIRE(down == count);
    }
    // each point is hit with probability 2n / 77: binomial counts within 5 sigma
    const double p = 2.0 * static_cast<double>(count) / 77.0, mean = trials * p, sd = std::sqrt(trials * p * (1 - p));
    for (int h : hits) CHECK(std::abs(h - mean) < 5 * sd);
  }
}

TEST_CASE("noise intensity grows with difficulty") {
  HeightNoiseConfig c;
  c.intensity_at_0 = 0.2;
  c.intensity_at_1 = 1.0;
  c.salt_pepper_probability = 0.1;
  Rng rng(5);
  Index easy = 0, hard = 0;
  for (int t = 0; t < 500; ++t) {
    Vector<float> a = step_map(11, 7), b = step_map(11, 7);
    easy += apply_salt_pepper(a, 11, 7, c, 0.0, rng);
    hard += apply_salt_pepper(b, 11, 7, c, 1.0, rng);
  }
  CHECK(double(hard) > 3.0 * double(easy));
  CHECK(c.intensity(0.5) == doctest::Approx(0.6));
}

TEST_CASE("chamfering rounds edges and leaves flat regions alone") {
  Vector<float> m = step_map(11, 7);
  const Vector<float> clean = m;
  const Index changed = chamfer_edges(m, 11, 7, 1, 0.05);
  CHECK(changed > 0);
  // far from the step (rows 0-2 and 8-10) nothing changes
  for (Index i : {0, 1, 2, 8, 9, 10})
    for (Index j = 0; j < 7; ++j) CHECK(m(i * 7 + j) == clean(i * 7 + j));
  // the 0.2 m jump between rows 4 and 5 is spread out
  double worst = 0;
  for (Index i = 0; i + 1 < 11; ++i) worst = std::max(worst, double(std::abs(m((i + 1) * 7) - m(i * 7))));
  CHECK(worst < 0.1);
  Vector<float> flat = Vector<float>::Constant(77, 0.3f);
  CHECK(chamfer_edges(flat, 11, 7, 2, 0.05) == 0);
}

TEST_CASE("delay: a fixed lag, and random refresh at the configured rate") {
  HeightNoiseConfig c;
  c.delay_frames = 2;
  MapDelay lag(c);
  Rng rng(1);
  for (int t = 0; t < 6; ++t) {
    const Vector<float> fresh = Vector<float>::Constant(3, float(t));
    CHECK(lag.observe(fresh, rng)(0) == float(std::max(0, t - 2)));
  }
  c.delay_frames = 0;
  c.delay_probability = 0.2;
  MapDelay random(c);
  int stale = 0;
  for (int t = 0; t < 5000; ++t) {
    const Vector<float> fresh = Vector<float>::Constant(1, float(t));
    stale += random.observe(fresh, rng)(0) != float(t);
  }
  CHECK(std::abs(stale / 5000.0 - 0.2) < 4 * std::sqrt(0.2 * 0.8 / 5000.0));
}

TEST_CASE("noise is deterministic per seed and validated") {
  HeightNoiseConfig c;
  c.gaussian = 0.01;
  Vector<float> a = step_map(11, 7), b = step_map(11, 7);
  Rng r1(9), r2(9);
  apply_additive_noise(a, c, 0.5, r1);
  apply_salt_pepper(a, 11, 7, c, 0.5, r1);
  apply_additive_noise(b, c, 0.5, r2);
  apply_salt_pepper(b, 11, 7, c, 0.5, r2);
  CHECK(a == b);
  const EpisodeMapNoise e = draw_episode_map_noise(c, r1);
  CHECK(std::abs(e.yaw) <= 0.2);
  CHECK(validate(c).ok());
  c.salt_pepper_probability = 0.7;
  CHECK_FALSE(validate(c).ok());
  c = {};
  c.chamfer_radius_min = 0.2;
  c.chamfer_radius_max = 0.1;
  CHECK_FALSE(validate(c).ok());
}
