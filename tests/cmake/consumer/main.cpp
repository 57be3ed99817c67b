// SPDX-License-Identifier: BSD-3-Clause
// (the parts it uses; the header check compiles cmoe/cmoe.hpp itself)
#include <cmoe/io/nn_formats.hpp>
#include <cmoe/nn.hpp>
#include <cmoe/version.hpp>

#include <cstdio>

int main() {
  cmoe::Rng rng(1);
  const auto mlp = cmoe::make_mlp<float>({4, 8, 2}, cmoe::Activation::ELU, rng);
  auto ws = cmoe::make_workspace(mlp, 1);
  cmoe::Vector<float> x = cmoe::Vector<float>::Ones(4);
  const cmoe::Vector<float> y = cmoe::forward(mlp, ws, x);
  auto bytes = cmoe::io::encode_model(mlp, cmoe::io::Encoding::MessagePack);
  if (!bytes) return 1;
  auto back = cmoe::io::load_model_from_memory<cmoe::Mlp<float>>(bytes.value().data(),
                                                                 bytes.value().size());
  if (!back) return 2;
  auto ws2 = cmoe::make_workspace(back.value(), 1);
  const cmoe::Vector<float> y2 = cmoe::forward(back.value(), ws2, x);
  std::printf("cmoe %s consumer: y = [%g, %g]\n", cmoe::version(), y(0), y(1));
  return y == y2 ? 0 : 3;
}
