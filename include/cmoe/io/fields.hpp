// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Strict, non-throwing readers for the fields of a parsed document. Each returns the value or
/// an `Error` whose path is the field's JSON pointer and which says what was expected and what
/// was found.

#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/io/document.hpp"

#include <cmath>             // isfinite
#include <cstdint>           // int64_t
#include <initializer_list>  // initializer_list
#include <limits>            // numeric_limits
#include <string>            // string

namespace cmoe::io {

/// Ok when `j` is an object; otherwise a WrongType error at `path`.
inline Status expect_object(const Json& j, const std::string& path) {
  if (j.is_object()) return {};
  return make_error(ErrorCode::WrongType, path, "an object", describe(j));
}

/// Ok when every key of the object `j` is one of `allowed`; otherwise an UnknownField error
/// naming the first other key.
inline Status check_keys(const Json& j, const std::string& path,
                         std::initializer_list<const char*> allowed) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    bool known = false;
    for (const char* a : allowed) known = known || it.key() == a;
    if (!known) {
      std::string list;
      for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
      return make_error(ErrorCode::UnknownField, child_path(path, it.key()), "one of: " + list,
                        "\"" + it.key() + "\"");
    }
  }
  return {};
}

/// The member `key` of the object `j`, or null when absent.
inline const Json* find_field(const Json& j, const std::string& key) {
  auto it = j.find(key);
  return it == j.end() ? nullptr : &*it;
}

/// The member `key` of the object `j`, or a MissingField error.
inline Result<const Json*> require_field(const Json& j, const std::string& path,
                                         const std::string& key) {
  const Json* f = find_field(j, key);
  if (f == nullptr)
    return make_error(ErrorCode::MissingField, child_path(path, key), "a value", "nothing");
  return f;
}

/// An integer in [lo, hi]. Floats with an integral value are not accepted.
inline Result<std::int64_t> read_int(const Json& j, const std::string& path, std::int64_t lo,
                                     std::int64_t hi) {
  const std::string range =
      "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  if (j.is_number_unsigned()) {
    const auto u = j.get<std::uint64_t>();
    if (u > static_cast<std::uint64_t>(hi))
      return make_error(ErrorCode::OutOfRange, path, range, std::to_string(u));
    const auto v = static_cast<std::int64_t>(u);
    if (v < lo) return make_error(ErrorCode::OutOfRange, path, range, std::to_string(v));
    return v;
  }
  if (j.is_number_integer()) {
    const auto v = j.get<std::int64_t>();
    if (v < lo || v > hi) return make_error(ErrorCode::OutOfRange, path, range, std::to_string(v));
    return v;
  }
  return make_error(ErrorCode::WrongType, path, range, describe(j));
}

/// A finite number in [lo, hi] (integers are accepted).
inline Result<double> read_number(const Json& j, const std::string& path,
                                  double lo = -std::numeric_limits<double>::max(),
                                  double hi = std::numeric_limits<double>::max()) {
  if (!j.is_number()) return make_error(ErrorCode::WrongType, path, "a number", describe(j));
  const double v = j.get<double>();
  if (!std::isfinite(v))
    return make_error(ErrorCode::NonFinite, path, "a finite number", describe(j));
  if (v < lo || v > hi) {
    return make_error(ErrorCode::OutOfRange, path,
                      "a number in [" + Json(lo).dump() + ", " + Json(hi).dump() + "]",
                      describe(j));
  }
  return v;
}

/// A string.
inline Result<std::string> read_string(const Json& j, const std::string& path) {
  if (!j.is_string()) return make_error(ErrorCode::WrongType, path, "a string", describe(j));
  return j.get<std::string>();
}

/// A boolean.
inline Result<bool> read_bool(const Json& j, const std::string& path) {
  if (!j.is_boolean()) return make_error(ErrorCode::WrongType, path, "true or false", describe(j));
  return j.get<bool>();
}

/// An array of [min_len, max_len] integers, each in [lo, hi].
inline Result<std::vector<Index>> read_index_list(const Json& j, const std::string& path,
                                                  std::size_t min_len, std::size_t max_len,
                                                  std::int64_t lo, std::int64_t hi) {
  if (!j.is_array() || j.size() < min_len || j.size() > max_len)
    return make_error(
        ErrorCode::WrongType, path,
        "an array of " + std::to_string(min_len) + " to " + std::to_string(max_len) + " integers",
        describe(j));
  std::vector<Index> out;
  for (std::size_t k = 0; k < j.size(); ++k) {
    auto v = read_int(j[k], child_path(path, k), lo, hi);
    if (!v) return v.error();
    out.push_back(static_cast<Index>(v.value()));
  }
  return out;
}

/// The member `key` of `j`, read with `read` (one of the readers above) at its own path; a
/// MissingField error when absent. `read_field(j, path, "eps", read_number, 0.0, 1.0)`.
template <class Reader, class... Args>
auto read_field(const Json& j, const std::string& path, const std::string& key, Reader&& read,
                Args&&... args) -> decltype(read(j, path, std::forward<Args>(args)...)) {
  auto f = require_field(j, path, key);
  if (!f) return f.error();
  return read(*f.value(), child_path(path, key), std::forward<Args>(args)...);
}

}  // namespace cmoe::io
