// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Heightfields and maps as images, with no image library: 8-bit grayscale PGM (P5) and PNG.
/// The PNG writer stores the pixels in uncompressed deflate blocks (with the CRC-32 and Adler-32
/// the format requires), so any viewer reads it; files are about one byte per pixel.
///
/// `to_gray` maps heights linearly from [lo, hi] to [0, 255] (black low, white high); NaN maps
/// to 0. Images are row-major, the first row at the top: `heightfield_image` puts +x to the
/// right and +y up, so a walking direction reads left to right.

#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/terrain/heightfield.hpp"

#include <algorithm>  // clamp, min
#include <cmath>      // isfinite, lround
#include <cstdint>    // uint8_t, uint32_t
#include <fstream>    // ofstream
#include <string>     // string
#include <vector>     // vector

namespace cmoe {

/// An 8-bit grayscale image, row-major, `width` x `height`.
struct GrayImage {
  Index width = 0, height = 0;
  std::vector<std::uint8_t> pixels;  ///< height rows of width bytes
  std::uint8_t& at(Index x, Index y) { return pixels[static_cast<std::size_t>(y * width + x)]; }
  std::uint8_t at(Index x, Index y) const { return pixels[static_cast<std::size_t>(y * width + x)]; }
};

inline GrayImage make_image(Index width, Index height, std::uint8_t fill = 0) {
  GrayImage g;
  g.width = width;
  g.height = height;
  g.pixels.assign(static_cast<std::size_t>(width * height), fill);
  return g;
}

inline std::uint8_t to_gray(double v, double lo, double hi) noexcept {
  if (!std::isfinite(v) || !(hi > lo)) return 0;
  const double u = std::clamp((v - lo) / (hi - lo), 0.0, 1.0);
  return static_cast<std::uint8_t>(std::lround(255.0 * u));
}

/// A heightfield as an image, one pixel per `stride` cells (+x right, +y up), heights in [lo, hi].
inline GrayImage heightfield_image(const Heightfield& h, double lo, double hi, Index stride = 1) {
  stride = std::max<Index>(1, stride);
  const Index w = h.nx() / stride, ht = h.ny() / stride;
  GrayImage g = make_image(std::max<Index>(1, w), std::max<Index>(1, ht));
  for (Index x = 0; x < g.width; ++x)
    for (Index y = 0; y < g.height; ++y)
      g.at(x, g.height - 1 - y) = to_gray(h.heights(std::min(x * stride, h.nx() - 1), std::min(y * stride, h.ny() - 1)), lo, hi);
  return g;
}

/// A rows x cols map (x outer) as an image, each point a `scale` x `scale` square, x to the
/// right (forward), y up (left).
inline GrayImage map_image(const ConstVectorRef<float>& map, Index rows, Index cols, double lo,
                           double hi, Index scale = 16) {
  GrayImage g = make_image(rows * scale, cols * scale);
  for (Index ix = 0; ix < rows; ++ix)
    for (Index iy = 0; iy < cols; ++iy) {
      const std::uint8_t v = to_gray(map(ix * cols + iy), lo, hi);
      for (Index a = 0; a < scale; ++a)
        for (Index b = 0; b < scale; ++b) g.at(ix * scale + a, (cols - 1 - iy) * scale + b) = v;
    }
  return g;
}

/// Copies `src` into `dst` with its top-left corner at (x, y) (clipped).
inline void paste(GrayImage& dst, const GrayImage& src, Index x, Index y) {
  for (Index j = 0; j < src.height; ++j)
    for (Index i = 0; i < src.width; ++i)
      if (x + i >= 0 && x + i < dst.width && y + j >= 0 && y + j < dst.height) dst.at(x + i, y + j) = src.at(i, j);
}

inline Status write_pgm(const GrayImage& g, const std::string& path) {
  std::ofstream out(path, std::ios::binary);
  if (!out) return make_error(ErrorCode::Io, path, "a writable file", "cannot open");
  out << "P5\n" << g.width << " " << g.height << "\n255\n";
  out.write(reinterpret_cast<const char*>(g.pixels.data()), static_cast<std::streamsize>(g.pixels.size()));
  if (!out) return make_error(ErrorCode::Io, path, "written", "write failed");
  return {};
}

namespace detail {
inline std::uint32_t crc32(const std::uint8_t* p, std::size_t n, std::uint32_t crc = 0) {
  crc = ~crc;
  for (std::size_t i = 0; i < n; ++i) {
    crc ^= p[i];
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}
inline void put_be32(std::vector<std::uint8_t>& v, std::uint32_t x) {
  for (int s = 24; s >= 0; s -= 8) v.push_back(static_cast<std::uint8_t>(x >> s));
}
inline void png_chunk(std::vector<std::uint8_t>& out, const char* type, const std::vector<std::uint8_t>& data) {
  put_be32(out, static_cast<std::uint32_t>(data.size()));
  std::vector<std::uint8_t> body(type, type + 4);
  body.insert(body.end(), data.begin(), data.end());
  out.insert(out.end(), body.begin(), body.end());
  put_be32(out, crc32(body.data(), body.size()));
}
}  // namespace detail

/// Writes an 8-bit grayscale PNG (uncompressed deflate).
inline Status write_png(const GrayImage& g, const std::string& path) {
  if (g.width < 1 || g.height < 1)
    return make_error(ErrorCode::InvalidArgument, path, "an image of at least 1 x 1", "empty");
  std::vector<std::uint8_t> raw;  // each row: filter byte 0, then the pixels
  raw.reserve(static_cast<std::size_t>((g.width + 1) * g.height));
  for (Index y = 0; y < g.height; ++y) {
    raw.push_back(0);
    raw.insert(raw.end(), g.pixels.begin() + static_cast<long>(y * g.width),
               g.pixels.begin() + static_cast<long>((y + 1) * g.width));
  }
  std::vector<std::uint8_t> z = {0x78, 0x01};  // zlib header, no compression
  std::uint32_t a = 1, b = 0;
  for (std::uint8_t c : raw) {
    a = (a + c) % 65521u;
    b = (b + a) % 65521u;
  }
  for (std::size_t at = 0; at < raw.size() || at == 0;) {
    const std::size_t n = std::min<std::size_t>(65535, raw.size() - at);
    const bool last = at + n >= raw.size();
    z.push_back(last ? 1 : 0);
    z.push_back(static_cast<std::uint8_t>(n & 0xFF));
    z.push_back(static_cast<std::uint8_t>(n >> 8));
    z.push_back(static_cast<std::uint8_t>(~n & 0xFF));
    z.push_back(static_cast<std::uint8_t>((~n >> 8) & 0xFF));
    z.insert(z.end(), raw.begin() + static_cast<long>(at), raw.begin() + static_cast<long>(at + n));
    at += n;
    if (last) break;
  }
  detail::put_be32(z, (b << 16) | a);
  std::vector<std::uint8_t> png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  std::vector<std::uint8_t> ihdr;
  detail::put_be32(ihdr, static_cast<std::uint32_t>(g.width));
  detail::put_be32(ihdr, static_cast<std::uint32_t>(g.height));
  ihdr.insert(ihdr.end(), {8, 0, 0, 0, 0});  // 8-bit, grayscale, deflate, no filter, no interlace
  detail::png_chunk(png, "IHDR", ihdr);
  detail::png_chunk(png, "IDAT", z);
  detail::png_chunk(png, "IEND", {});
  std::ofstream out(path, std::ios::binary);
  if (!out) return make_error(ErrorCode::Io, path, "a writable file", "cannot open");
  out.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
  if (!out) return make_error(ErrorCode::Io, path, "written", "write failed");
  return {};
}

}  // namespace cmoe
