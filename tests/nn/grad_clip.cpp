// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/nn/grad_clip.hpp"

#include "../support/approx.hpp"
#include "../support/golden.hpp"

#include <doctest/doctest.h>

#include <limits>

using namespace cmoe;
using namespace cmoe::test;

namespace {
// A gradient holder with three tensors, standing in for a model's grad.
struct ThreeTensors {
  using Scalar = float;
  Matrix<float> a, c;
  Vector<float> b;
  template <class Self, class F>
  static void visit(Self& self, const std::string& prefix, F&& f) {
    f(prefix + "a", self.a);
    f(prefix + "b", self.b);
    f(prefix + "c", self.c);
  }
};
}  // namespace

TEST_CASE("clip_grad_norm matches torch.nn.utils.clip_grad_norm_ (float)") {
  const Json& g = golden("nn.json")["clip_grad_norm"];
  ThreeTensors t;
  t.a = as_matrix<float>(g["before"][0]);
  t.b = as_vector<float>(g["before"][1]);
  t.c = as_matrix<float>(g["before"][2]);
  const double total = clip_grad_norm(tensors(t), g["max_norm"].get<double>());
  CHECK(total == doctest::Approx(g["total_norm"].get<double>()).epsilon(1e-6));
  CHECK(rel_error(t.a, as_matrix<float>(g["after"][0])) <= 1e-6);
  CHECK(rel_error(t.b, as_vector<float>(g["after"][1])) <= 1e-6);
  CHECK(rel_error(t.c, as_matrix<float>(g["after"][2])) <= 1e-6);
  CHECK(global_norm(tensors(t)) == doctest::Approx(1.0).epsilon(1e-5));
}

TEST_CASE("clip_grad_norm leaves small and non-finite gradients untouched") {
  ThreeTensors t;
  t.a = Matrix<float>::Constant(2, 2, 0.1f);
  t.b = Vector<float>::Constant(3, 0.1f);
  t.c = Matrix<float>::Zero(1, 1);
  const ThreeTensors before = t;
  CHECK(clip_grad_norm(tensors(t), 10.0) == doctest::Approx(std::sqrt(7 * 0.01)).epsilon(1e-6));
  CHECK(t.a == before.a);
  t.c(0, 0) = std::numeric_limits<float>::quiet_NaN();
  const double n = clip_grad_norm(tensors(t), 1e-3);
  CHECK(std::isnan(n));
  CHECK(t.a == before.a);
  CHECK(t.b == before.b);
}
