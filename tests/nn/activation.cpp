// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/nn/activation.hpp"
#include "cmoe/core/rng.hpp"

#include "../support/approx.hpp"
#include "../support/finite_diff.hpp"
#include "../support/golden.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <string>

using namespace cmoe;
using namespace cmoe::test;

namespace {
const std::pair<const char*, Activation> kActs[] = {
    {"elu", Activation::ELU}, {"relu", Activation::ReLU}, {"tanh", Activation::Tanh}};
}

TEST_CASE("activations and their backward match PyTorch (float)") {
  const Json& g = golden("nn.json")["activations"];
  const Vector<float> z = as_vector<float>(g["z"]);
  for (const auto& entry : kActs) {
    const char* name = entry.first;
    const Activation act = entry.second;
    INFO("case " << name);
    Vector<float> y = z;
    activate(act, y);
    // ELU is exp(z) - 1 as PyTorch computes it, so float results agree to rounding
    CHECK(rel_error(y, as_vector<float>(g[name]["y"])) <= 1e-6);
    const Vector<float> dy = as_vector<float>(g[name]["dy"]);
    Vector<float> dz(z.size());
    activation_backward(act, y, dy, dz);
    CHECK(rel_error(dz, as_vector<float>(g[name]["dz"])) <= 1e-5);
  }
}

TEST_CASE("activation backward equals finite differences (double)") {
  Rng rng(7);
  Vector<double> z(40);
  fill_normal(rng, z, 0.0, 2.0);
  Vector<double> w(40);
  fill_normal(rng, w);
  for (Activation act :
       {Activation::Identity, Activation::ReLU, Activation::ELU, Activation::Tanh}) {
    INFO("activation " << to_string(act));
    auto loss = [&] {
      Vector<double> y = z;
      activate(act, y);
      return y.dot(w);
    };
    Vector<double> y = z;
    activate(act, y);
    Vector<double> dz(40);
    activation_backward(act, y, w, dz);
    CHECK(rel_error(dz, numeric_gradient(loss, z)) <= 1e-7);
  }
}

TEST_CASE("activation names round-trip and unknown names are refused") {
  for (Activation a : {Activation::Identity, Activation::ReLU, Activation::ELU, Activation::Tanh}) {
    Activation back = Activation::Identity;
    REQUIRE(activation_from_string(to_string(a), back));
    CHECK(back == a);
  }
  Activation out = Activation::Tanh;
  CHECK_FALSE(activation_from_string("gelu", out));
  CHECK(out == Activation::Tanh);
}

TEST_CASE("activations propagate NaN and keep the branch form's values, vectorised or not") {
  // sizes that exercise full SIMD packets and the scalar tail
  for (Index n : {1, 7, 16, 37}) {
    Vector<float> z(n);
    for (Index i = 0; i < n; ++i) z(i) = static_cast<float>(i % 5) - 2.5f + 0.1f * static_cast<float>(i);
    z(n / 2) = std::numeric_limits<float>::quiet_NaN();
    for (const auto& entry : kActs) {
      INFO("activation " << std::string(entry.first) << ", n " << n);
      Vector<float> y = z;
      activate(entry.second, y);
      CHECK(std::isnan(y(n / 2)));
      for (Index i = 0; i < n; ++i) {
        if (i == n / 2) continue;
        const float x = z(i);
        const float want = entry.second == Activation::ELU    ? (x > 0 ? x : std::exp(x) - 1.0f)
                           : entry.second == Activation::ReLU ? (x > 0 ? x : 0.0f)
                                                              : std::tanh(x);
        CHECK(y(i) == doctest::Approx(want).epsilon(1e-6));
        if (x > 0 && entry.second != Activation::Tanh) CHECK(y(i) == x);  // exact on the linear side
      }
      Vector<float> dz(n);
      activation_backward(entry.second, y, Vector<float>::Ones(n), dz);
      CHECK(std::isnan(dz(n / 2)) == (entry.second != Activation::ReLU));
    }
  }
}
