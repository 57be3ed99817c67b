// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// What the tools parse alike: numbers, NAME=VALUE pairs, the output directory.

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

/// NAME=VALUE (a finite number) into its parts; false if it is not that.
inline bool parse_name_value(const std::string& kv, std::string& name, double& value) {
  const std::size_t eq = kv.find('=');
  if (eq == std::string::npos || eq == 0 || !parse_number(kv.c_str() + eq + 1, value)) return false;
  name = kv.substr(0, eq);
  return true;
}

/// Creates the output directory (and its parents); false with a message on stderr.
inline bool make_out_dir(const std::string& out) {
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) std::fprintf(stderr, "--out %s: %s\n", out.c_str(), ec.message().c_str());
  return !ec;
}

}  // namespace cmoe_tools
