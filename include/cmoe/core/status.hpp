// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Errors for loading and construction: `Error`, `Status` (ok or an error) and `Result<T>`
/// (a value or an error). Nothing here throws; `value_or_throw()` is an opt-in wrapper that
/// exists only when exceptions are enabled.
///
/// An error names where it happened and what was wrong:
///
///     policy.json: /tensors/gating_network.0.weight/shape: shape mismatch: expected [128, 157],
///     found [128, 156]

#include "cmoe/core/config.hpp"

#include <optional>  // optional
#include <string>    // string
#include <utility>   // move
#include <variant>   // variant, get_if

#ifndef CMOE_NO_EXCEPTIONS
#include <stdexcept>  // runtime_error
#endif

namespace cmoe {

/// What kind of thing went wrong.
enum class ErrorCode {
  Io,                  ///< the file cannot be opened or read
  TooLarge,            ///< a file, a shape or a size is above the configured bound
  Parse,               ///< malformed or truncated JSON / MessagePack
  Format,              ///< not a cmoe model file, or a wrong model kind
  Version,             ///< a format version this build does not read
  MissingField,        ///< a required field is absent
  UnknownField,        ///< a field this format does not define
  WrongType,           ///< a field of the wrong JSON type
  MissingTensor,       ///< a tensor the model needs is absent
  UnknownTensor,       ///< a tensor the model does not have
  ShapeMismatch,       ///< a tensor of the wrong shape
  SizeMismatch,        ///< a tensor whose data length does not match its shape
  NonFinite,           ///< NaN or Inf where finite numbers are required
  OutOfRange,          ///< a value outside its allowed range
  InvalidArgument,     ///< a bad argument to a constructor or function
  TestVectorMismatch,  ///< a model's embedded test vector does not reproduce
};

/// Short lower-case name of an error code ("shape mismatch").
inline const char* to_string(ErrorCode code) noexcept {
  switch (code) {
    case ErrorCode::Io: return "cannot read";
    case ErrorCode::TooLarge: return "too large";
    case ErrorCode::Parse: return "parse error";
    case ErrorCode::Format: return "wrong format";
    case ErrorCode::Version: return "unsupported version";
    case ErrorCode::MissingField: return "missing field";
    case ErrorCode::UnknownField: return "unknown field";
    case ErrorCode::WrongType: return "wrong type";
    case ErrorCode::MissingTensor: return "missing tensor";
    case ErrorCode::UnknownTensor: return "unknown tensor";
    case ErrorCode::ShapeMismatch: return "shape mismatch";
    case ErrorCode::SizeMismatch: return "size mismatch";
    case ErrorCode::NonFinite: return "non-finite value";
    case ErrorCode::OutOfRange: return "out of range";
    case ErrorCode::InvalidArgument: return "invalid argument";
    case ErrorCode::TestVectorMismatch: return "test vector mismatch";
  }
  return "error";
}

/// A described failure. Every field but `code` may be empty.
struct Error {
  ErrorCode code = ErrorCode::InvalidArgument;
  std::string file;      ///< the file being read
  std::string path;      ///< JSON pointer inside the file ("/tensors/0.weight/shape")
  std::string expected;  ///< what was expected ("[128, 157]")
  std::string found;     ///< what was found ("[128, 156]")
  std::string detail;    ///< anything else worth saying

  /// "file: path: code: expected E, found F (detail)" with the empty parts left out.
  std::string message() const {
    std::string m;
    if (!file.empty()) m += file + ": ";
    if (!path.empty()) m += path + ": ";
    m += to_string(code);
    if (!expected.empty()) m += ": expected " + expected;
    if (!found.empty()) m += (expected.empty() ? ": found " : ", found ") + found;
    if (!detail.empty()) m += " (" + detail + ")";
    return m;
  }
};

/// Builds an `Error` in one expression: `make_error(ErrorCode::ShapeMismatch, path, "[3]", "[4]")`.
inline Error make_error(ErrorCode code, std::string path = {}, std::string expected = {},
                        std::string found = {}, std::string detail = {}) {
  Error e;
  e.code = code;
  e.path = std::move(path);
  e.expected = std::move(expected);
  e.found = std::move(found);
  e.detail = std::move(detail);
  return e;
}

#ifndef CMOE_NO_EXCEPTIONS
/// Thrown only by the opt-in `value_or_throw()` / `throw_if_error()` wrappers.
class Exception : public std::runtime_error {
 public:
  explicit Exception(Error e) : std::runtime_error(e.message()), error_(std::move(e)) {}
  const Error& error() const noexcept { return error_; }

 private:
  Error error_;
};
#endif

/// Ok, or an `Error`.
class [[nodiscard]] Status {
 public:
  /// An ok status.
  Status() = default;
  /// A failed status (implicit, so a function returning `Status` can `return make_error(...)`).
  Status(Error e) : error_(std::move(e)) {}  // NOLINT(google-explicit-constructor)

  bool ok() const noexcept { return !error_.has_value(); }
  explicit operator bool() const noexcept { return ok(); }
  /// The error; only valid when `!ok()`.
  const Error& error() const noexcept {
    CMOE_ASSERT(!ok(), "Status::error() on an ok status");
    return *error_;
  }
  Error& error() noexcept {
    CMOE_ASSERT(!ok(), "Status::error() on an ok status");
    return *error_;
  }
  /// "ok" or the error's message.
  std::string message() const { return ok() ? std::string("ok") : error_->message(); }

#ifndef CMOE_NO_EXCEPTIONS
  /// Throws `cmoe::Exception` if this is an error.
  void throw_if_error() const {
    if (!ok()) throw Exception(*error_);
  }
#endif

 private:
  std::optional<Error> error_;
};

/// A value of type `T`, or an `Error`.
template <class T>
class [[nodiscard]] Result {
 public:
  Result(T value) : data_(std::move(value)) {}      // NOLINT(google-explicit-constructor)
  Result(Error error) : data_(std::move(error)) {}  // NOLINT(google-explicit-constructor)

  bool ok() const noexcept { return std::holds_alternative<T>(data_); }
  explicit operator bool() const noexcept { return ok(); }

  /// The value; only valid when `ok()`.
  T& value() & noexcept { return *checked_value(); }
  const T& value() const& noexcept { return *checked_value(); }
  T&& value() && noexcept { return std::move(*checked_value()); }
  T* operator->() noexcept { return checked_value(); }
  const T* operator->() const noexcept { return checked_value(); }

  /// The error; only valid when `!ok()`.
  const Error& error() const noexcept {
    const Error* e = std::get_if<Error>(&data_);
    CMOE_ASSERT(e != nullptr, "Result::error() on a value");
    return *e;
  }
  /// Ok, or a copy of the error.
  Status status() const { return ok() ? Status() : Status(error()); }

#ifndef CMOE_NO_EXCEPTIONS
  /// The value, or throws `cmoe::Exception` carrying the error.
  T value_or_throw() && {
    if (!ok()) throw Exception(error());
    return std::move(*std::get_if<T>(&data_));
  }
#endif

 private:
  T* checked_value() noexcept {
    T* v = std::get_if<T>(&data_);
    CMOE_ASSERT(v != nullptr, "Result::value() on an error");
    return v;
  }
  const T* checked_value() const noexcept {
    const T* v = std::get_if<T>(&data_);
    CMOE_ASSERT(v != nullptr, "Result::value() on an error");
    return v;
  }

  std::variant<T, Error> data_;
};

}  // namespace cmoe
