// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/nn/parameters.hpp"
#include "cmoe/nn/mlp.hpp"

#include <doctest/doctest.h>

using namespace cmoe;

TEST_CASE("tensor views alias the model's storage and line up with the gradient's") {
  Rng rng(1);
  Mlp<float> m = make_mlp<float>({3, 4, 2}, Activation::ELU, rng);
  MlpGrad<float> g(m);
  auto P = tensors(m);
  auto G = tensors(g);
  REQUIRE(same_layout(P, G));
  REQUIRE(P.size() == 4);
  CHECK(P[0].data == m.layers[0].W.data());
  CHECK(G[3].data == g.layers[1].db.data());
  P[0].matrix()(1, 2) = 5.0f;
  CHECK(m.layers[0].W(1, 2) == 5.0f);
  CHECK(P[0].flat().size() == 12);

  const Mlp<float>& cm = m;
  auto C = tensors(cm);
  static_assert(std::is_same_v<decltype(C), TensorList<const float>>);
  CHECK(C[1].data == m.layers[0].b.data());

  g.layers[0].dW.setOnes();
  set_zero(g);
  CHECK(g.layers[0].dW.isZero());
  CHECK(parameter_count(m) == 3 * 4 + 4 + 4 * 2 + 2);

  Mlp<float> other({3, 5, 2}, Activation::ELU);
  CHECK_FALSE(same_layout(P, tensors(other)));
}
