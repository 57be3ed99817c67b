// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/terrain/image.hpp"

#include <doctest/doctest.h>

#include <fstream>
#include <limits>
#include <iterator>
#include <string>
#include <vector>

using namespace cmoe;

namespace {
std::vector<unsigned char> read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<unsigned char>(std::istreambuf_iterator<char>(in), {});
}
std::uint32_t be32(const std::vector<unsigned char>& v, std::size_t at) {
  return (std::uint32_t(v[at]) << 24) | (std::uint32_t(v[at + 1]) << 16) | (std::uint32_t(v[at + 2]) << 8) |
         std::uint32_t(v[at + 3]);
}
}  // namespace

TEST_CASE("CRC-32 has the standard check value") {
  const std::string s = "123456789";
  CHECK(detail::crc32(reinterpret_cast<const std::uint8_t*>(s.data()), s.size()) == 0xCBF43926u);
}

TEST_CASE("PNG and PGM files hold the image") {
  GrayImage g = make_image(3, 2);
  for (Index y = 0; y < 2; ++y)
    for (Index x = 0; x < 3; ++x) g.at(x, y) = static_cast<std::uint8_t>(10 * y + x);
  const std::string png = std::string(CMOE_TEST_TMP_DIR) + "/image.png";
  REQUIRE(write_png(g, png).ok());
  const auto f = read_all(png);
  REQUIRE(f.size() > 8 + 25 + 12);
  const unsigned char sig[] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  for (int i = 0; i < 8; ++i) CHECK(f[std::size_t(i)] == sig[i]);
  CHECK(be32(f, 8) == 13);  // IHDR length
  CHECK(std::string(f.begin() + 12, f.begin() + 16) == "IHDR");
  CHECK(be32(f, 16) == 3);
  CHECK(be32(f, 20) == 2);
  CHECK(f[24] == 8);  // bit depth
  CHECK(f[25] == 0);  // grayscale
  // the file ends with the IEND chunk and its well-known CRC
  CHECK(be32(f, f.size() - 4) == 0xAE426082u);
  // IDAT: zlib header, one stored block with each row's filter byte 0 then the pixels
  const std::size_t idat = 8 + 25;
  CHECK(std::string(f.begin() + long(idat + 4), f.begin() + long(idat + 8)) == "IDAT");
  const std::size_t z = idat + 8;
  CHECK(f[z] == 0x78);
  CHECK(f[z + 2] == 1);  // final stored block
  const std::vector<unsigned char> rows(f.begin() + long(z + 7), f.begin() + long(z + 7 + 8));
  CHECK(rows == std::vector<unsigned char>{0, 0, 1, 2, 0, 10, 11, 12});
  const std::string pgm = std::string(CMOE_TEST_TMP_DIR) + "/image.pgm";
  REQUIRE(write_pgm(g, pgm).ok());
  const auto p = read_all(pgm);
  CHECK(std::string(p.begin(), p.begin() + 11) == "P5\n3 2\n255\n");
  CHECK(p.back() == 12);
  CHECK_FALSE(write_png(g, "/nonexistent-directory/x.png").ok());
}

TEST_CASE("heightfield images put +x right and +y up") {
  Heightfield h = make_heightfield(4, 3, 0.1);
  h.heights(3, 2) = 1.0f;  // far x, far y: the top-right pixel
  const GrayImage g = heightfield_image(h, 0.0, 1.0);
  CHECK(g.width == 4);
  CHECK(g.height == 3);
  CHECK(g.at(3, 0) == 255);
  CHECK(g.at(0, 2) == 0);
  CHECK(to_gray(std::numeric_limits<double>::quiet_NaN(), 0, 1) == 0);
}
