// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// One tensor in a model file:
///
///     "0.weight": {"dtype": "float32", "shape": [128, 450], "data": [...]}
///
/// `shape` is PyTorch's (rank 1 for vectors, rank 2 for matrices) and `data` is the tensor
/// flattened in row-major (C) order, as `tensor.flatten().tolist()` gives it. In JSON `data` is
/// an array of numbers written in the shortest form that reads back to the same float; in
/// MessagePack it is a bin of little-endian IEEE-754 values of the dtype. A reader accepts
/// either form. Loading checks, in order: the entry's fields, dtype, shape (integers, bounded,
/// then equal to the model's), data length, and that every value is finite and fits the
/// model's scalar type.

#include "cmoe/core/status.hpp"
#include "cmoe/io/document.hpp"
#include "cmoe/io/fields.hpp"
#include "cmoe/nn/parameters.hpp"

#include <charconv>     // to_chars
#include <cmath>        // isfinite, isnan, abs, signbit
#include <cstdint>      // uint8_t, uint32_t, uint64_t
#include <cstring>      // memcpy
#include <limits>       // numeric_limits
#include <string>       // string
#include <type_traits>  // is_same_v

namespace cmoe::io {

/// The file dtype name of a scalar type: "float32" or "float64".
template <class S>
constexpr const char* dtype_name() noexcept {
  static_assert(std::is_same_v<S, float> || std::is_same_v<S, double>, "float or double");
  return std::is_same_v<S, float> ? "float32" : "float64";
}

namespace detail {

inline bool host_is_little_endian() noexcept {
  const std::uint16_t probe = 1;
  std::uint8_t first = 0;
  std::memcpy(&first, &probe, 1);
  return first == 1;
}

// Reads one little-endian IEEE-754 value of `width` bytes (4 or 8) as double.
inline double load_le(const std::uint8_t* p, int width) noexcept {
  std::uint8_t b[8];
  for (int i = 0; i < width; ++i) b[i] = host_is_little_endian() ? p[i] : p[width - 1 - i];
  if (width == 4) {
    float f;
    std::memcpy(&f, b, 4);
    return static_cast<double>(f);
  }
  double d;
  std::memcpy(&d, b, 8);
  return d;
}

// Appends one value as little-endian bytes.
template <class S>
void store_le(std::vector<std::uint8_t>& out, S v) {
  std::uint8_t b[sizeof(S)];
  std::memcpy(b, &v, sizeof(S));
  for (std::size_t i = 0; i < sizeof(S); ++i)
    out.push_back(host_is_little_endian() ? b[i] : b[sizeof(S) - 1 - i]);
}

inline std::string shape_string(const std::int64_t* dims, int rank) {
  std::string s = "[";
  for (int i = 0; i < rank; ++i) s += (i ? ", " : "") + std::to_string(dims[i]);
  return s + "]";
}

template <class T>
std::string shape_string(const TensorView<T>& v) {
  const std::int64_t d[2] = {static_cast<std::int64_t>(v.rows), static_cast<std::int64_t>(v.cols)};
  return shape_string(d, v.rank);
}

// Appends the shortest decimal form that reads back to exactly `v`. Negative zero is written
// "-0.0": a bare "-0" would be read as the integer 0 and lose its sign.
template <class S>
void append_number(std::string& out, S v) {
  if (v == S(0) && std::signbit(v)) {
    out += "-0.0";
    return;
  }
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

}  // namespace detail

/// Appends one tensor entry as JSON text ({"dtype": ..., "shape": ..., "data": [...]}).
/// The caller checks finiteness first (JSON has no NaN or Inf).
template <class T>
void append_tensor_json(std::string& out, const TensorView<T>& v) {
  using S = std::remove_const_t<T>;
  out += "{\"dtype\": \"";
  out += dtype_name<S>();
  out += "\", \"shape\": " + detail::shape_string(v) + ", \"data\": [";
  // row-major order: element (i, j) of the column-major storage
  bool first = true;
  for (Index i = 0; i < v.rows; ++i) {
    for (Index j = 0; j < v.cols; ++j) {
      if (!first) out += ", ";
      first = false;
      detail::append_number(out, v.data[j * v.rows + i]);
    }
  }
  out += "]}";
}

/// One tensor entry as a JSON value whose data is a MessagePack bin.
template <class T>
Json tensor_binary_json(const TensorView<T>& v) {
  using S = std::remove_const_t<T>;
  std::vector<std::uint8_t> bytes;
  bytes.reserve(static_cast<std::size_t>(v.size()) * sizeof(S));
  for (Index i = 0; i < v.rows; ++i)
    for (Index j = 0; j < v.cols; ++j) detail::store_le(bytes, v.data[j * v.rows + i]);
  Json t = Json::object();
  t["dtype"] = dtype_name<S>();
  t["shape"] = v.rank == 1 ? Json::array({v.rows}) : Json::array({v.rows, v.cols});
  t["data"] = Json::binary(std::move(bytes));
  return t;
}

/// Ok when every value of `v` is finite; otherwise a NonFinite error naming the tensor.
template <class T>
Status check_finite(const TensorView<T>& v, const std::string& path) {
  for (Index i = 0; i < v.rows; ++i)
    for (Index j = 0; j < v.cols; ++j)
      if (!std::isfinite(v.data[j * v.rows + i]))
        return make_error(ErrorCode::NonFinite, path, "finite values",
                          "a non-finite value at flat index " + std::to_string(i * v.cols + j));
  return {};
}

/// Reads the entry `t` (at JSON pointer `path`) into the storage of `v`, whose shape is the
/// model's. Nothing is written to `v` unless the shape, length and dtype are right; a value
/// error may leave `v` partly written (the caller discards the model then).
template <class S>
Status read_tensor(const Json& t, const std::string& path, const TensorView<S>& v,
                   const LoadOptions& opt) {
  if (Status s = expect_object(t, path); !s) return s;
  if (Status s = check_keys(t, path, {"dtype", "shape", "data"}); !s) return s;

  // dtype
  auto dt = require_field(t, path, "dtype");
  if (!dt) return dt.error();
  auto dname = read_string(*dt.value(), child_path(path, "dtype"));
  if (!dname) return dname.error();
  int width = 0;
  if (dname.value() == "float32") {
    width = 4;
  } else if (dname.value() == "float64") {
    width = 8;
  } else {
    return make_error(ErrorCode::OutOfRange, child_path(path, "dtype"),
                      "\"float32\" or \"float64\"", "\"" + dname.value() + "\"");
  }

  // shape: integers, bounded, then equal to the model's
  auto sh = require_field(t, path, "shape");
  if (!sh) return sh.error();
  const std::string shape_path = child_path(path, "shape");
  const Json& shape = *sh.value();
  if (!shape.is_array() || shape.size() > 8)
    return make_error(ErrorCode::WrongType, shape_path, "an array of at most 8 integers",
                      describe(shape));
  std::int64_t dims[8] = {};
  std::int64_t count = 1;
  for (std::size_t k = 0; k < shape.size(); ++k) {
    auto d = read_int(shape[k], child_path(shape_path, k), 0, opt.max_elements);
    if (!d) return d.error();
    dims[k] = d.value();
    if (dims[k] != 0 && count > opt.max_elements / dims[k])
      return make_error(ErrorCode::TooLarge, shape_path,
                        "at most " + std::to_string(opt.max_elements) + " elements",
                        detail::shape_string(dims, static_cast<int>(k + 1)) + " and more");
    count *= dims[k];
  }
  const std::int64_t expected_dims[2] = {static_cast<std::int64_t>(v.rows),
                                         static_cast<std::int64_t>(v.cols)};
  bool same = static_cast<int>(shape.size()) == v.rank;
  for (int k = 0; same && k < v.rank; ++k) same = dims[k] == expected_dims[k];
  if (!same)
    return make_error(ErrorCode::ShapeMismatch, shape_path, detail::shape_string(v),
                      detail::shape_string(dims, static_cast<int>(shape.size())));

  // data: numbers or little-endian bytes, exactly count values
  auto da = require_field(t, path, "data");
  if (!da) return da.error();
  const std::string data_path = child_path(path, "data");
  const Json& data = *da.value();
  const auto n = static_cast<std::size_t>(count);
  auto store = [&](std::size_t flat, double value) -> Status {
    if (!std::isfinite(value))
      return make_error(ErrorCode::NonFinite, child_path(data_path, flat), "a finite number",
                        std::isnan(value) ? "nan" : (value > 0 ? "inf" : "-inf"));
    if (std::is_same_v<S, float> &&
        std::abs(value) > static_cast<double>(std::numeric_limits<float>::max()))
      return make_error(ErrorCode::OutOfRange, child_path(data_path, flat),
                        "a value representable as float32", Json(value).dump());
    const auto i = static_cast<Index>(flat / static_cast<std::size_t>(v.cols));
    const auto j = static_cast<Index>(flat % static_cast<std::size_t>(v.cols));
    v.data[j * v.rows + i] = static_cast<S>(value);
    return {};
  };
  if (data.is_binary()) {
    const auto& bytes = data.get_binary();
    const std::size_t want = n * static_cast<std::size_t>(width);
    if (bytes.size() != want)
      return make_error(ErrorCode::SizeMismatch, data_path, std::to_string(want) + " bytes",
                        std::to_string(bytes.size()) + " bytes");
    for (std::size_t k = 0; k < n; ++k)
      if (Status s =
              store(k, detail::load_le(bytes.data() + k * static_cast<std::size_t>(width), width));
          !s)
        return s;
    return {};
  }
  if (!data.is_array())
    return make_error(ErrorCode::WrongType, data_path, "an array of numbers or binary data",
                      describe(data));
  if (data.size() != n)
    return make_error(ErrorCode::SizeMismatch, data_path, std::to_string(n) + " values",
                      std::to_string(data.size()) + " values");
  for (std::size_t k = 0; k < n; ++k) {
    const Json& e = data[k];
    if (!e.is_number())
      return make_error(ErrorCode::WrongType, child_path(data_path, k), "a number", describe(e));
    if (Status s = store(k, e.get<double>()); !s) return s;
  }
  return {};
}

}  // namespace cmoe::io
