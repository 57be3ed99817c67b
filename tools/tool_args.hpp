// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// What the tools parse alike: numbers, the output directory.

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <system_error>

namespace cmoe_tools {

inline bool parse_number(const char* s, double& out) {
  char* end = nullptr;
  out = std::strtod(s, &end);
  return end != s && *end == '\0' && std::isfinite(out);
}

/// Creates the output directory (and its parents); false with a message on stderr.
inline bool make_out_dir(const std::string& out) {
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) std::fprintf(stderr, "--out %s: %s\n", out.c_str(), ec.message().c_str());
  return !ec;
}

}  // namespace cmoe_tools
