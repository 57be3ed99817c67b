// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/nn/mlp.hpp"
#include "cmoe/nn/parameters.hpp"

#include "../support/approx.hpp"
#include "../support/finite_diff.hpp"
#include "../support/golden.hpp"

#include <doctest/doctest.h>

#include <string>

using namespace cmoe;
using namespace cmoe::test;

namespace {

template <class S>
Mlp<S> mlp_from_golden(const Json& c) {
  std::vector<Index> dims = c["dims"].get<std::vector<Index>>();
  Activation hidden = Activation::Identity, output = Activation::Identity;
  REQUIRE(activation_from_string(c["hidden_activation"].get<std::string>().c_str(), hidden));
  REQUIRE(activation_from_string(c["output_activation"].get<std::string>().c_str(), output));
  Mlp<S> m(dims, hidden, output);
  for (auto& t : tensors(m)) {
    const Json& p = c["params"][t.name];
    if (t.rank == 1) {
      t.flat() = as_vector<S>(p);
    } else {
      t.matrix() = as_matrix<S>(p);
    }
  }
  return m;
}

}  // namespace

TEST_CASE("Mlp matches nn.Sequential forward and every gradient (float)") {
  for (const char* name : {"mlp_elu", "mlp_elu_out", "mlp_relu_tanh"}) {
    INFO("case " << name);
    const Json& c = golden("nn.json")[name];
    const Mlp<float> m = mlp_from_golden<float>(c);
    const Matrix<float> x = as_batch<float>(c["x"]);
    auto ws = make_workspace(m, x.cols());
    REQUIRE(check_workspace(m, ws));
    const Matrix<float> y = forward(m, ws, x);
    CHECK(rel_error(y, as_batch<float>(c["y"])) <= 1e-5);

    MlpGrad<float> g(m);
    Matrix<float> dx(m.n_in(), x.cols());
    backward(m, ws, as_batch<float>(c["dy"]), g, dx);
    CHECK(rel_error(dx, as_batch<float>(c["dx"])) <= 1e-5);
    for (const auto& t : tensors(g)) {
      CAPTURE(t.name);
      const Json& ref = c["grads"][t.name];
      if (t.rank == 1) {
        CHECK(rel_error(t.flat(), as_vector<float>(ref)) <= 1e-5);
      } else {
        CHECK(rel_error(t.matrix(), as_matrix<float>(ref)) <= 1e-5);
      }
    }
  }
}

TEST_CASE("Mlp backward equals finite differences for every parameter (double)") {
  const std::pair<Activation, Activation> combos[] = {{Activation::ELU, Activation::Identity},
                                                      {Activation::ELU, Activation::ELU},
                                                      {Activation::ReLU, Activation::Tanh},
                                                      {Activation::Tanh, Activation::ReLU}};
  for (const auto& combo : combos) {
    const Activation hidden = combo.first, output = combo.second;
    INFO("hidden " << to_string(hidden) << ", output " << to_string(output));
    Rng rng(11);
    Mlp<double> m = make_mlp<double>({5, 7, 6, 3}, hidden, rng, output);
    Matrix<double> x(5, 4), w(3, 4);
    fill_normal(rng, x, 0.0, 1.5);
    fill_normal(rng, w);
    auto ws = make_workspace(m, 4);
    auto loss = [&] { return (forward(m, ws, x).array() * w.array()).sum(); };
    forward(m, ws, x);
    MlpGrad<double> g(m);
    Matrix<double> dx(5, 4);
    backward(m, ws, w, g, dx);
    auto pv = tensors(m);
    auto gv = tensors(g);
    REQUIRE(same_layout(pv, gv));
    for (std::size_t i = 0; i < pv.size(); ++i) {
      CAPTURE(pv[i].name);
      const Vector<double> num = numeric_gradient(loss, pv[i].data, pv[i].size());
      CHECK(rel_error(gv[i].flat(), num) <= 1e-6);
    }
    CHECK(rel_error(dx, numeric_gradient(loss, x)) <= 1e-6);
  }
}

TEST_CASE("Mlp float and double agree and batch 1 equals a column of the batch") {
  Rng rng(12);
  const Mlp<double> md = make_mlp<double>({157, 512, 256, 128, 12}, Activation::ELU, rng);
  const Mlp<float> mf = md.cast<float>();
  Matrix<double> x(157, 6);
  fill_normal(rng, x);
  auto wsd = make_workspace(md, 6);
  auto wsf = make_workspace(mf, 6);
  const Matrix<double> yd = forward(md, wsd, x);
  const Matrix<float> yf = forward(mf, wsf, x.cast<float>());
  CHECK(rel_error(yf, yd) <= 1e-5);
  for (Index j = 0; j < 6; ++j) {
    const Vector<float> xj = x.col(j).cast<float>();
    const Vector<float> yj = forward(mf, wsf, xj);
    CHECK(wsf.batch == 1);
    CHECK(rel_error(yj, yf.col(j)) <= 1e-6);
  }
}

TEST_CASE("Mlp names its tensors like nn.Sequential and counts parameters") {
  Mlp<float> actor({157, 512, 256, 128, 12}, Activation::ELU);
  const auto t = tensors(actor);
  REQUIRE(t.size() == 8);
  const char* expected[] = {"0.weight", "0.bias", "2.weight", "2.bias",
                            "4.weight", "4.bias", "6.weight", "6.bias"};
  for (std::size_t i = 0; i < 8; ++i) CHECK(t[i].name == expected[i]);
  CHECK(t[0].rows == 512);
  CHECK(t[0].cols == 157);
  CHECK(t[0].rank == 2);
  CHECK(t[1].rank == 1);
  // one expert actor of the official network: 1,233,340 / 5 experts (reference table)
  CHECK(parameter_count(actor) == 246668);
  CHECK(actor.dims() == std::vector<Index>{157, 512, 256, 128, 12});
  CHECK(actor.activation(0) == Activation::ELU);
  CHECK(actor.activation(3) == Activation::Identity);
  const auto named = tensors(actor, "experts.0.actor.");
  CHECK(named[6].name == "experts.0.actor.6.weight");
}

TEST_CASE("check_workspace rejects a workspace of another shape") {
  Mlp<float> a({4, 8, 2}, Activation::ELU), b({4, 9, 2}, Activation::ELU);
  auto ws = make_workspace(a, 3);
  CHECK(check_workspace(a, ws));
  CHECK_FALSE(check_workspace(b, ws));
  MlpWorkspace<float> empty;
  CHECK_FALSE(check_workspace(a, empty));
}

TEST_CASE("validate_mlp_dims") {
  CHECK(validate_mlp_dims({3, 4}).ok());
  CHECK(validate_mlp_dims({3}).error().code == ErrorCode::InvalidArgument);
  const Status s = validate_mlp_dims({3, 0, 2});
  REQUIRE_FALSE(s.ok());
  CHECK(s.error().code == ErrorCode::OutOfRange);
  CHECK(s.error().path == "/1");
}
