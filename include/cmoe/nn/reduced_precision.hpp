// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Reduced-precision weight storage for batch-1 inference, where a policy step is bound by the
/// bytes of weights it reads: bf16 (each weight's upper 16 bits, rounded to nearest even as
/// PyTorch's conversion; half the bytes) and int8 (round(W / s) with one scale s = max |W_row| /
/// 127 per output row; a quarter). Both are converted to fp32 as they are read and accumulate
/// in fp32.
///
/// Layout: a weight matrix (n_out x n_in) is stored in panels of kPanelRows = 16 rows, each
/// panel column after column (element (i, j) at ((i / 16) n_in + j) 16 + i % 16; the last
/// panel padded with zero rows; bf16 interleaves a panel column's 16 values, see
/// panel_offset_bf16), so that the kernel streams every panel front to back, four panels (64
/// rows) at a time with their accumulators in registers. The kernels use AVX-512F,
/// AVX2 + FMA or SSE2 when the build targets them, plain loops otherwise; the layout does not
/// depend on the build.

#include "cmoe/core/config.hpp"
#include "cmoe/core/types.hpp"

#include <cstdint>  // uint16_t, uint32_t, int8_t
#include <cstring>  // memcpy
#include <type_traits>  // is_same_v

// (CMOE_REDUCED_PRECISION_PORTABLE: the plain loops whatever the build targets, for tests)
#if defined(CMOE_REDUCED_PRECISION_PORTABLE)
#elif defined(__AVX512F__) && defined(__AVX512DQ__)
#include <immintrin.h>
#define CMOE_RP_AVX512 1
#elif defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define CMOE_RP_AVX2 1
#elif defined(__SSE2__) || defined(_M_X64)
#include <emmintrin.h>
#define CMOE_RP_SSE2 1
#endif

namespace cmoe {

/// How a layer's weights are stored (see the file comment). F32 is the model's own.
enum class WeightFormat : std::uint8_t { F32, BF16, Int8 };

inline const char* to_string(WeightFormat f) noexcept {
  switch (f) {
    case WeightFormat::F32: return "f32";
    case WeightFormat::BF16: return "bf16";
    case WeightFormat::Int8: return "int8";
  }
  return "?";
}

inline constexpr Index kPanelRows = 16;

/// Elements a panel-layout matrix of n_out x n_in occupies (rows padded to 16).
constexpr Index panel_storage_size(Index n_out, Index n_in) noexcept {
  return (n_out + kPanelRows - 1) / kPanelRows * kPanelRows * n_in;
}
/// Where element (i, j) of an n_out x n_in matrix lives in the panel layout (int8).
constexpr Index panel_offset(Index i, Index j, Index n_in) noexcept {
  return ((i / kPanelRows) * n_in + j) * kPanelRows + i % kPanelRows;
}
/// The same for bf16, whose 16 values of a panel column are stored interleaved (rows 0, 8, 1,
/// 9, ..., 7, 15): read as eight 32-bit words, word k holds rows k and k + 8, and one mask and
/// one shift turn them into the fp32 rows 8-15 and 0-7.
constexpr Index panel_offset_bf16(Index i, Index j, Index n_in) noexcept {
  const Index r = i % kPanelRows;
  return ((i / kPanelRows) * n_in + j) * kPanelRows + (r < 8 ? 2 * r : 2 * (r - 8) + 1);
}

/// fp32 bits -> bf16 bits, rounded to nearest even; NaN stays a (quiet) NaN, +-Inf stays +-Inf,
/// values that round past the largest bf16 become +-Inf.
constexpr std::uint16_t float_to_bf16_bits(std::uint32_t f) noexcept {
  if ((f & 0x7f800000u) == 0x7f800000u && (f & 0x007fffffu) != 0) return static_cast<std::uint16_t>((f >> 16) | 0x0040u);
  return static_cast<std::uint16_t>((f + 0x7fffu + ((f >> 16) & 1u)) >> 16);
}
inline std::uint16_t float_to_bf16(float x) noexcept {
  std::uint32_t u = 0;
  std::memcpy(&u, &x, sizeof u);
  return float_to_bf16_bits(u);
}
inline float bf16_to_float(std::uint16_t h) noexcept {
  const std::uint32_t u = static_cast<std::uint32_t>(h) << 16;
  float f = 0;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

namespace detail {

// 16 fp32 lanes (one panel column) in the widest registers the build has; v16_load reads a
// panel column of bf16 (interleaved, see panel_offset_bf16) or int8 codes as fp32
#if defined(CMOE_RP_AVX512)
struct V16 {
  __m512 v;
};
inline V16 v16_zero() noexcept { return {_mm512_setzero_ps()}; }
inline V16 v16_set1(float x) noexcept { return {_mm512_set1_ps(x)}; }
inline V16 v16_fma(V16 w, V16 x, V16 acc) noexcept { return {_mm512_fmadd_ps(w.v, x.v, acc.v)}; }
inline void v16_store(float* p, V16 a) noexcept { _mm512_storeu_ps(p, a.v); }
inline V16 v16_load(const std::uint16_t* p) noexcept {  // (the remainder path; see panel_gemv_bf16)
  const __m256i w = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
  const __m256 lo = _mm256_castsi256_ps(_mm256_slli_epi32(w, 16));                          // rows 0-7
  const __m256 hi = _mm256_castsi256_ps(_mm256_and_si256(w, _mm256_set1_epi32(-65536)));  // rows 8-15
  return {_mm512_insertf32x8(_mm512_castps256_ps512(lo), hi, 1)};
}
// four bf16 panels, two columns per 512-bit load: the load holds columns j and j + 1 of a panel
// (8 words each), the shift gives rows 0-7 of both, the mask rows 8-15 of both; the halves of
// each accumulator are summed at the end
inline void panel4_bf16_avx512(const std::uint16_t* CMOE_RESTRICT w0, Index n_in, Index stride,
                               const float* CMOE_RESTRICT x, float* out /* 64 */) noexcept {
  const __m512i mask = _mm512_set1_epi32(-65536);
  const std::uint16_t* CMOE_RESTRICT w1 = w0 + stride;
  const std::uint16_t* CMOE_RESTRICT w2 = w1 + stride;
  const std::uint16_t* CMOE_RESTRICT w3 = w2 + stride;
  __m512 l0 = _mm512_setzero_ps(), l1 = l0, l2 = l0, l3 = l0, h0 = l0, h1 = l0, h2 = l0, h3 = l0;
  // (every accumulator named: at -O2 compilers do not unroll, and an array of them would live in memory)
#define CMOE_RP_STEP(w, l, h)                                                                      \
  {                                                                                                \
    const __m512i v = _mm512_loadu_si512(reinterpret_cast<const void*>((w) + j * kPanelRows));     \
    l = _mm512_fmadd_ps(_mm512_castsi512_ps(_mm512_slli_epi32(v, 16)), xj, l);                    \
    h = _mm512_fmadd_ps(_mm512_castsi512_ps(_mm512_and_si512(v, mask)), xj, h);                   \
  }
  Index j = 0;
  for (; j + 2 <= n_in; j += 2) {
    const __m512 xj = _mm512_insertf32x8(_mm512_set1_ps(x[j]), _mm256_set1_ps(x[j + 1]), 1);
    CMOE_RP_STEP(w0, l0, h0)
    CMOE_RP_STEP(w1, l1, h1)
    CMOE_RP_STEP(w2, l2, h2)
    CMOE_RP_STEP(w3, l3, h3)
  }
#undef CMOE_RP_STEP
  const auto finish = [&](const std::uint16_t* w, __m512 lo, __m512 hi, float* o) {
    __m256 l = _mm256_add_ps(_mm512_castps512_ps256(lo), _mm512_extractf32x8_ps(lo, 1));
    __m256 h = _mm256_add_ps(_mm512_castps512_ps256(hi), _mm512_extractf32x8_ps(hi, 1));
    if (j < n_in) {  // an odd column count: the last column alone
      const __m256i v = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(w + j * kPanelRows));
      const __m256 xl = _mm256_set1_ps(x[j]);
      l = _mm256_fmadd_ps(_mm256_castsi256_ps(_mm256_slli_epi32(v, 16)), xl, l);
      h = _mm256_fmadd_ps(_mm256_castsi256_ps(_mm256_and_si256(v, _mm256_set1_epi32(-65536))), xl, h);
    }
    _mm256_storeu_ps(o, l);
    _mm256_storeu_ps(o + 8, h);
  };
  finish(w0, l0, h0, out);
  finish(w1, l1, h1, out + 16);
  finish(w2, l2, h2, out + 32);
  finish(w3, l3, h3, out + 48);
}
inline V16 v16_load(const std::int8_t* p) noexcept {
  return {_mm512_cvtepi32_ps(_mm512_cvtepi8_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p))))};
}
#elif defined(CMOE_RP_AVX2)
struct V16 {
  __m256 lo, hi;  // rows 0-7, 8-15
};
inline V16 v16_zero() noexcept { return {_mm256_setzero_ps(), _mm256_setzero_ps()}; }
inline V16 v16_set1(float x) noexcept { return {_mm256_set1_ps(x), _mm256_set1_ps(x)}; }
inline V16 v16_fma(V16 w, V16 x, V16 acc) noexcept {
  return {_mm256_fmadd_ps(w.lo, x.lo, acc.lo), _mm256_fmadd_ps(w.hi, x.hi, acc.hi)};
}
inline void v16_store(float* p, V16 a) noexcept {
  _mm256_storeu_ps(p, a.lo);
  _mm256_storeu_ps(p + 8, a.hi);
}
inline V16 v16_load(const std::uint16_t* p) noexcept {
  const __m256i w = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
  return {_mm256_castsi256_ps(_mm256_slli_epi32(w, 16)), _mm256_castsi256_ps(_mm256_and_si256(w, _mm256_set1_epi32(-65536)))};
}
inline V16 v16_load(const std::int8_t* p) noexcept {
  const __m128i q = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
  return {_mm256_cvtepi32_ps(_mm256_cvtepi8_epi32(q)), _mm256_cvtepi32_ps(_mm256_cvtepi8_epi32(_mm_srli_si128(q, 8)))};
}
#elif defined(CMOE_RP_SSE2)
struct V16 {
  __m128 a, b, c, d;  // rows 0-3, 4-7, 8-11, 12-15
};
inline V16 v16_zero() noexcept { return {_mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps()}; }
inline V16 v16_set1(float x) noexcept {
  const __m128 v = _mm_set1_ps(x);
  return {v, v, v, v};
}
inline V16 v16_fma(V16 w, V16 x, V16 acc) noexcept {
  return {_mm_add_ps(acc.a, _mm_mul_ps(w.a, x.a)), _mm_add_ps(acc.b, _mm_mul_ps(w.b, x.b)),
          _mm_add_ps(acc.c, _mm_mul_ps(w.c, x.c)), _mm_add_ps(acc.d, _mm_mul_ps(w.d, x.d))};
}
inline void v16_store(float* p, V16 v) noexcept {
  _mm_storeu_ps(p, v.a);
  _mm_storeu_ps(p + 4, v.b);
  _mm_storeu_ps(p + 8, v.c);
  _mm_storeu_ps(p + 12, v.d);
}
inline V16 v16_load(const std::uint16_t* p) noexcept {
  const __m128i u = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));      // rows 0-3 | 8-11
  const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 8));  // rows 4-7 | 12-15
  const __m128i mask = _mm_set1_epi32(-65536);
  return {_mm_castsi128_ps(_mm_slli_epi32(u, 16)), _mm_castsi128_ps(_mm_slli_epi32(v, 16)),
          _mm_castsi128_ps(_mm_and_si128(u, mask)), _mm_castsi128_ps(_mm_and_si128(v, mask))};
}
inline V16 v16_load(const std::int8_t* p) noexcept {
  const __m128i q = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
  // each byte to the top of a 32-bit lane, then an arithmetic shift back down: sign extension
  const __m128i lo = _mm_unpacklo_epi8(q, q), hi = _mm_unpackhi_epi8(q, q);
  return {_mm_cvtepi32_ps(_mm_srai_epi32(_mm_unpacklo_epi16(lo, lo), 24)),
          _mm_cvtepi32_ps(_mm_srai_epi32(_mm_unpackhi_epi16(lo, lo), 24)),
          _mm_cvtepi32_ps(_mm_srai_epi32(_mm_unpacklo_epi16(hi, hi), 24)),
          _mm_cvtepi32_ps(_mm_srai_epi32(_mm_unpackhi_epi16(hi, hi), 24))};
}
#else
struct V16 {
  float v[16];
};
inline V16 v16_zero() noexcept { return {}; }
inline V16 v16_set1(float x) noexcept {
  V16 a;
  for (float& f : a.v) f = x;
  return a;
}
inline V16 v16_fma(V16 w, V16 x, V16 acc) noexcept {
  for (int k = 0; k < 16; ++k) acc.v[k] += w.v[k] * x.v[k];
  return acc;
}
inline void v16_store(float* p, V16 a) noexcept { std::memcpy(p, a.v, sizeof a.v); }
inline V16 v16_load(const std::uint16_t* p) noexcept {
  V16 a;
  for (int r = 0; r < 16; ++r) a.v[r] = bf16_to_float(p[r < 8 ? 2 * r : 2 * (r - 8) + 1]);
  return a;
}
inline V16 v16_load(const std::int8_t* p) noexcept {
  V16 a;
  for (int k = 0; k < 16; ++k) a.v[k] = static_cast<float>(p[k]);
  return a;
}
#endif

// out = W x for a panel-layout W (n_out x n_in) of bf16 or int8 codes; out holds n_out values
template <class T>
CMOE_REALTIME void panel_gemv(const T* CMOE_RESTRICT W, Index n_out, Index n_in, const float* CMOE_RESTRICT x,
                              float* CMOE_RESTRICT out) noexcept {
  const Index panels = (n_out + kPanelRows - 1) / kPanelRows;
  const Index stride = n_in * kPanelRows;  // one panel
  const auto put = [&](Index p, V16 a) {
    if ((p + 1) * kPanelRows <= n_out) {
      v16_store(out + p * kPanelRows, a);
    } else {  // the padded last panel
      float tmp[kPanelRows];
      v16_store(tmp, a);
      for (Index r = 0; p * kPanelRows + r < n_out; ++r) out[p * kPanelRows + r] = tmp[r];
    }
  };
  Index p = 0;
#if defined(CMOE_RP_AVX512)
  if constexpr (std::is_same_v<T, std::uint16_t>) {
    for (; p + 4 <= panels && (p + 4) * kPanelRows <= n_out; p += 4)
      panel4_bf16_avx512(W + p * stride, n_in, stride, x, out + p * kPanelRows);
  }
#endif
  for (; p + 4 <= panels; p += 4) {  // 64 rows, four streams, four accumulators
    const T* w0 = W + p * stride;
    const T* w1 = w0 + stride;
    const T* w2 = w1 + stride;
    const T* w3 = w2 + stride;
    V16 a0 = v16_zero(), a1 = v16_zero(), a2 = v16_zero(), a3 = v16_zero();
    for (Index j = 0; j < n_in; ++j) {
      const V16 xj = v16_set1(x[j]);
      const Index o = j * kPanelRows;
      a0 = v16_fma(v16_load(w0 + o), xj, a0);
      a1 = v16_fma(v16_load(w1 + o), xj, a1);
      a2 = v16_fma(v16_load(w2 + o), xj, a2);
      a3 = v16_fma(v16_load(w3 + o), xj, a3);
    }
    put(p, a0);
    put(p + 1, a1);
    put(p + 2, a2);
    put(p + 3, a3);
  }
  for (; p < panels; ++p) {  // the rest (the small layers: actions, gate, latents), one panel at a time
    const T* w = W + p * stride;
    V16 a = v16_zero();
    for (Index j = 0; j < n_in; ++j) a = v16_fma(v16_load(w + j * kPanelRows), v16_set1(x[j]), a);
    put(p, a);
  }
}

}  // namespace detail

/// The ISA the reduced-precision kernels were compiled for.
inline const char* reduced_precision_isa() noexcept {
#if defined(CMOE_RP_AVX512)
  return "AVX-512F";
#elif defined(CMOE_RP_AVX2)
  return "AVX2+FMA";
#elif defined(CMOE_RP_SSE2)
  return "SSE2";
#else
  return "portable loops";
#endif
}

}  // namespace cmoe
