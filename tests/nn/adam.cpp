// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/nn/adam.hpp"
#include "cmoe/nn/linear.hpp"

#include "../support/approx.hpp"
#include "../support/golden.hpp"

#include <doctest/doctest.h>

using namespace cmoe;
using namespace cmoe::test;

TEST_CASE("Adam reproduces torch.optim.Adam step by step (float)") {
  const Json& g = golden("nn.json")["adam"];
  const Matrix<float> x = as_batch<float>(g["x"]);
  const Matrix<float> target = as_batch<float>(g["target"]);
  for (const char* label : {"default", "weight_decay"}) {
    INFO("case " << label);
    const Json& c = g[label];
    AdamOptions o;
    o.lr = c["options"]["lr"].get<double>();
    o.beta1 = c["options"]["beta1"].get<double>();
    o.beta2 = c["options"]["beta2"].get<double>();
    o.eps = c["options"]["eps"].get<double>();
    o.weight_decay = c["options"]["weight_decay"].get<double>();
    REQUIRE(validate(o).ok());

    const Json& steps = c["steps"];
    Linear<float> lin;
    lin.W = as_matrix<float>(steps[0]["W"]);
    lin.b = as_vector<float>(steps[0]["b"]);
    LinearGrad<float> grad(lin);
    auto P = tensors(lin);
    auto G = tensors(grad);
    Adam<float> adam(P, o);
    REQUIRE(adam.matches(P, G));
    for (std::size_t k = 1; k < steps.size(); ++k) {
      CAPTURE(k);
      // loss = mean((W x + b - t)^2) over B x n_out, so dloss/dy = 2 (y - t) / (B n_out)
      Matrix<float> y(lin.n_out(), x.cols());
      forward(lin, x, y);
      const float loss = (y - target).squaredNorm() / static_cast<float>(y.size());
      CHECK(loss == doctest::Approx(steps[k]["loss"].get<double>()).epsilon(1e-5));
      const Matrix<float> dy = 2.0f * (y - target) / static_cast<float>(y.size());
      set_zero(grad);
      backward(lin, x, dy, grad);
      adam.step(P, G);
      CHECK(rel_error(lin.W, as_matrix<float>(steps[k]["W"])) <= 1e-5);
      CHECK(rel_error(lin.b, as_vector<float>(steps[k]["b"])) <= 1e-5);
    }
    CHECK(adam.step_count() == static_cast<std::int64_t>(steps.size() - 1));
  }
}

TEST_CASE("Adam options are range-checked and moments reset") {
  AdamOptions o;
  CHECK(validate(o).ok());
  o.lr = -1e-3;
  CHECK(validate(o).error().path == "lr");
  o = {};
  o.beta2 = 1.0;
  CHECK(validate(o).error().code == ErrorCode::OutOfRange);
  o = {};
  o.eps = std::nan("");
  CHECK_FALSE(validate(o).ok());

  Linear<double> lin(2, 2);
  LinearGrad<double> g(lin);
  g.dW.setOnes();
  auto P = tensors(lin);
  auto G = tensors(g);
  Adam<double> adam(P);
  adam.step(P, G);
  // the first Adam step moves every parameter by lr against the gradient's sign
  CHECK(lin.W(0, 0) == doctest::Approx(-1e-3).epsilon(1e-6));
  CHECK(lin.b(0) == 0.0);
  adam.reset();
  CHECK(adam.step_count() == 0);
  CHECK(adam.exp_avg()[0].isZero());

  Linear<double> other(3, 2);
  LinearGrad<double> og(other);
  CHECK_FALSE(adam.matches(tensors(other), tensors(og)));
}
