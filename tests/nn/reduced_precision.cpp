// SPDX-License-Identifier: BSD-3-Clause
// bf16 and int8 weights (nn/reduced_precision.hpp) through the embedded runtime, and gate-sparse
// inference. Also built with the kernels forced to AVX2, SSE2 and plain loops (tests/CMakeLists.txt).
#include "cmoe/deploy/embedded_policy.hpp"
#include "cmoe/deploy/embedded_view.hpp"
#include "cmoe/nn/reduced_precision.hpp"
#include "cmoe/policy/actor_critic.hpp"
#include "../support/golden.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <utility>
#include <vector>

using namespace cmoe;

namespace {
float from_bits(std::uint32_t u) {
  float f = 0;
  std::memcpy(&f, &u, sizeof f);
  return f;
}
// a host-side layer over a model Linear in `format`, with its storage
struct PackedLayer {
  std::vector<std::uint16_t> w16;
  std::vector<std::int8_t> w8;
  std::vector<float> scale;
  EmbeddedLinear e;
};
PackedLayer pack(const Linear<float>& l, WeightFormat f) {
  PackedLayer p;
  p.e = EmbeddedLinear{l.W.data(), l.b.data(), l.n_out(), l.n_in()};
  p.e.format = f;
  if (f == WeightFormat::BF16) {
    detail::pack_bf16(l.W, p.w16);
    p.e.W16 = p.w16.data();
  } else if (f == WeightFormat::Int8) {
    detail::quantize_int8(l.W, p.w8, p.scale);
    p.e.W8 = p.w8.data();
    p.e.scale = p.scale.data();
  }
  return p;
}
Linear<float> golden_linear(const test::Json& g) {
  Linear<float> l(13, 7);
  l.W = test::as_matrix<float>(g.at("W"));
  l.b = test::as_vector<float>(g.at("b"));
  return l;
}
}  // namespace

TEST_CASE("bf16 conversion rounds to nearest even as PyTorch does, specials included") {
  const std::string isa = reduced_precision_isa();
  MESSAGE("reduced-precision kernels: ", isa);
  const auto& g = test::golden("precision.json").at("bf16");
  const auto f = g.at("float_bits").get<std::vector<std::uint32_t>>();
  const auto want = g.at("bf16_bits").get<std::vector<std::uint32_t>>();
  REQUIRE(f.size() == want.size());
  REQUIRE(f.size() > 250);
  int mismatches = 0;
  for (std::size_t i = 0; i < f.size(); ++i) {
    const std::uint16_t got = float_to_bf16(from_bits(f[i]));
    if (got != want[i]) ++mismatches;
    CHECK_MESSAGE(got == want[i], "float bits ", f[i], ": got ", got, ", torch ", want[i]);
    CHECK(float_to_bf16_bits(f[i]) == got);
  }
  CHECK(mismatches == 0);
  // NaN stays NaN (quiet); the round trip is exact on bf16 values and within half a bf16 ulp
  CHECK(std::isnan(bf16_to_float(float_to_bf16(std::numeric_limits<float>::quiet_NaN()))));
  CHECK(std::isnan(bf16_to_float(float_to_bf16(from_bits(0x7f800001u)))));  // a signalling NaN
  for (float x : {1.0f, -2.5f, 0.15625f, 1e-30f}) {
    const float r = bf16_to_float(float_to_bf16(x));
    CHECK(std::abs(r - x) <= std::abs(x) * (1.0f / 256.0f));
    CHECK(bf16_to_float(float_to_bf16(r)) == r);
  }
}

TEST_CASE("bf16 and int8 layers compute PyTorch's quantised layers (odd sizes, a zero row)") {
  const auto& root = test::golden("precision.json");
  {
    const auto& g = root.at("linear_bf16");
    const Linear<float> l = golden_linear(g);
    const PackedLayer p = pack(l, WeightFormat::BF16);
    const Matrix<float> X = test::as_batch<float>(g.at("x"));
    const Matrix<double> Y = test::as_batch<double>(g.at("y"));
    for (Index b = 0; b < X.cols(); ++b) {
      float y[7];
      const Vector<float> x = X.col(b);
      detail::embedded_linear(p.e, x.data(), y);
      for (Index i = 0; i < 7; ++i) CHECK(std::abs(y[i] - Y(i, b)) <= 1e-5 * (1.0 + std::abs(Y(i, b))));
    }
    CHECK(p.e.weight_bytes() == 2 * 16 * 13 + 4 * 7);  // (7 rows padded to a 16-row panel)
  }
  {
    const auto& g = root.at("linear_int8");
    const Linear<float> l = golden_linear(g);
    const PackedLayer p = pack(l, WeightFormat::Int8);
    const Matrix<float> q = test::as_matrix<float>(g.at("q"));
    const Vector<float> scale = test::as_vector<float>(g.at("scale"));
    for (Index i = 0; i < 7; ++i) {
      CHECK(p.scale[static_cast<std::size_t>(i)] == scale(i));
      for (Index j = 0; j < 13; ++j)
        CHECK(static_cast<float>(p.w8[static_cast<std::size_t>(panel_offset(i, j, 13))]) == q(i, j));
    }
    CHECK(p.scale[3] == 1.0f);  // the zero row
    const Matrix<float> X = test::as_batch<float>(g.at("x"));
    const Matrix<double> Y = test::as_batch<double>(g.at("y"));
    for (Index b = 0; b < X.cols(); ++b) {
      float y[7];
      const Vector<float> x = X.col(b);
      detail::embedded_linear(p.e, x.data(), y);
      for (Index i = 0; i < 7; ++i) CHECK(std::abs(y[i] - Y(i, b)) <= 1e-5 * (1.0 + std::abs(Y(i, b))));
    }
    CHECK(p.e.weight_bytes() == 16 * 13 + 8 * 7);
  }
}

TEST_CASE("bf16 and int8 layers at the official widths against a double reference of their weights") {
  Rng rng(5);
  for (const auto& dims : {std::pair<Index, Index>{512, 157}, {256, 512}, {12, 128}, {5, 157}, {1, 3}}) {
    Linear<float> l(dims.second, dims.first);
    fill_normal(rng, l.W);
    l.W *= 0.05f;
    fill_normal(rng, l.b);
    Vector<float> x(dims.second);
    fill_normal(rng, x);
    for (WeightFormat f : {WeightFormat::BF16, WeightFormat::Int8}) {
      INFO(to_string(f), " ", dims.first, " x ", dims.second);
      const PackedLayer p = pack(l, f);
      // the weights the layer holds, dequantised, and the exact product in double
      Matrix<double> Wd(l.n_out(), l.n_in());
      for (Index j = 0; j < l.n_in(); ++j)
        for (Index i = 0; i < l.n_out(); ++i) {
          const std::size_t k = static_cast<std::size_t>(
              f == WeightFormat::BF16 ? panel_offset_bf16(i, j, l.n_in()) : panel_offset(i, j, l.n_in()));
          Wd(i, j) = f == WeightFormat::BF16 ? static_cast<double>(bf16_to_float(p.w16[k]))
                                             : static_cast<double>(p.scale[static_cast<std::size_t>(i)]) * p.w8[k];
          // each weight within the format's rounding of the original
          const double err = std::abs(Wd(i, j) - l.W(i, j));
          if (f == WeightFormat::BF16) CHECK(err <= std::abs(l.W(i, j)) / 256.0 + 1e-30);
          else CHECK(err <= 0.5 * p.scale[static_cast<std::size_t>(i)] * (1 + 1e-6));
        }
      const Vector<double> want = Wd * x.cast<double>() + l.b.cast<double>();
      std::vector<float> y(static_cast<std::size_t>(l.n_out()));
      detail::embedded_linear(p.e, x.data(), y.data());
      for (Index i = 0; i < l.n_out(); ++i)
        CHECK(std::abs(y[static_cast<std::size_t>(i)] - want(i)) <= 2e-6 * (1.0 + std::abs(want(i))) * std::sqrt(double(l.n_in())));
    }
  }
  // a non-finite weight gives a NaN row in int8 (as fp32 would), never a finite wrong answer
  Linear<float> l(4, 3);
  l.W.setConstant(0.5f);
  l.W(1, 2) = std::numeric_limits<float>::infinity();
  const PackedLayer p = pack(l, WeightFormat::Int8);
  const float x[4] = {1, 2, 3, 4};
  float y[3];
  detail::embedded_linear(p.e, x, y);
  CHECK(std::isfinite(y[0]));
  CHECK(std::isnan(y[1]));
  CHECK(std::isfinite(y[2]));
}

TEST_CASE("the official CMoE in bf16 and int8: actions close to fp32 with fewer bytes, and gate-sparse inference") {
  Rng rng(23);
  const ActorCritic<float> m = make_actor_critic<float>(official_config(), rng);
  const EmbeddedView f32 = make_embedded_view(m);
  const EmbeddedView b16 = make_embedded_view(m, WeightFormat::BF16);
  const EmbeddedView i8 = make_embedded_view(m, WeightFormat::Int8);
  const double bytes = static_cast<double>(f32.weight_bytes());
  CHECK(bytes > 5e6);
  CHECK(static_cast<double>(b16.weight_bytes()) < 0.51 * bytes);
  CHECK(static_cast<double>(i8.weight_bytes()) < 0.27 * bytes);
  struct alignas(64) Scratch {
    float f[16384];
  };
  static Scratch scratch;
  REQUIRE(embedded_scratch_size(f32.network) <= 16384);
  Vector<float> obs(527);
  double err_b16 = 0, err_i8 = 0;
  int sparse_steps = 0;
  for (int k = 0; k < 20; ++k) {
    fill_normal(rng, obs);
    float a[12], ab[12], ai[12], w[5];
    embedded_act(f32.network, scratch.f, obs.data(), a, w);
    embedded_act(b16.network, scratch.f, obs.data(), ab);
    embedded_act(i8.network, scratch.f, obs.data(), ai);
    for (int i = 0; i < 12; ++i) {
      err_b16 = std::max(err_b16, static_cast<double>(std::abs(ab[i] - a[i])));
      err_i8 = std::max(err_i8, static_cast<double>(std::abs(ai[i] - a[i])));
    }
    // gate-sparse: threshold 0 is the dense step bit for bit; a threshold skips exactly the
    // experts below it, reports their weight, and stays within the stated bound
    float a0[12];
    CHECK(embedded_act(f32.network, scratch.f, obs.data(), a0, nullptr, 0.0f) == 0.0f);
    CHECK(std::memcmp(a0, a, sizeof a) == 0);
    const float tau = 0.2f;
    float as[12];
    const float skipped = embedded_act(f32.network, scratch.f, obs.data(), as, nullptr, tau);
    auto ews = make_workspace(m.actors.experts[0], 1);
    Vector<double> want = Vector<double>::Zero(12);
    double mass = 0, fmax = 0;
    int top = 0;
    for (int e = 1; e < 5; ++e)
      if (w[e] > w[top]) top = e;
    for (int e = 0; e < 5; ++e) {
      const Vector<float> x = [&] {
        auto ws = make_workspace(m, 1, WorkspaceKind::Inference);
        build_policy_input(m, ws, obs);
        return Vector<float>(ws.policy_input.col(0));
      }();
      const Vector<float> fe = forward(m.actors.experts[static_cast<std::size_t>(e)], ews, x);
      fmax = std::max(fmax, static_cast<double>(fe.cwiseAbs().maxCoeff()));
      if (e != top && w[e] < tau) mass += w[e];
      else want += static_cast<double>(w[e]) * fe.cast<double>();
    }
    CHECK(static_cast<double>(skipped) == doctest::Approx(mass).epsilon(1e-5));
    if (skipped > 0) ++sparse_steps;
    // a threshold above every weight still runs the top expert: w_top f_top
    float a1[12];
    const float left = embedded_act(f32.network, scratch.f, obs.data(), a1, nullptr, 2.0f);
    CHECK(left == doctest::Approx(1.0 - w[top]).epsilon(1e-5));
    {
      auto ws = make_workspace(m, 1, WorkspaceKind::Inference);
      build_policy_input(m, ws, obs);
      const Vector<float> x = ws.policy_input.col(0);
      const Vector<float> ft = forward(m.actors.experts[static_cast<std::size_t>(top)], ews, x);
      for (int i = 0; i < 12; ++i) CHECK(a1[i] == doctest::Approx(w[top] * ft(i)).epsilon(1e-5));
    }
    for (int i = 0; i < 12; ++i) {
      CHECK(std::abs(as[i] - want(i)) <= 1e-4 * (1.0 + std::abs(want(i))));
      CHECK(std::abs(as[i] - a[i]) <= static_cast<double>(skipped) * fmax * (1 + 1e-4) + 1e-5);
    }
  }
  MESSAGE("max |action - fp32|: bf16 ", err_b16, ", int8 ", err_i8, "; steps with skipped experts ", sparse_steps);
  CHECK(sparse_steps > 0);
  CHECK(err_b16 > 0);  // the reduced weights are used
  CHECK(err_b16 < 1e-2);
  CHECK(err_i8 > 0);
  CHECK(err_i8 < 5e-2);
}
