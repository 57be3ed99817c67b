// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Reading a file into a JSON document, safely: the file size is bounded before it is read,
/// the encoding (JSON text or MessagePack) is detected from the first byte, parsing never
/// throws, nesting depth is bounded, and every failure becomes an `Error` naming the file.
/// Also the JSON-pointer and description helpers the loaders use for their messages.
///
/// Only io/ includes nlohmann/json.

#include "cmoe/core/status.hpp"

#include <nlohmann/json.hpp>

#include <cerrno>   // errno
#include <cmath>    // isnan, isinf
#include <cstdint>  // uint8_t
#include <cstdio>   // snprintf
#include <cstring>  // strerror
#include <fstream>  // ifstream
#include <string>   // string
#include <utility>  // move
#include <vector>   // vector

namespace cmoe::io {

using Json = nlohmann::json;

/// How a model file is encoded on disk.
enum class Encoding {
  Auto,         ///< saving: from the file extension (".json" -> Json, otherwise MessagePack)
  Json,         ///< JSON text; tensor data are arrays of numbers
  MessagePack,  ///< MessagePack; tensor data are raw little-endian IEEE-754 bytes (bin)
};

/// Bounds applied while reading untrusted files.
struct LoadOptions {
  std::size_t max_file_bytes = std::size_t(256) << 20;  ///< larger files are refused unread
  std::int64_t max_elements = std::int64_t(1) << 28;    ///< per tensor, and per model
  std::int64_t max_dim = std::int64_t(1) << 24;         ///< any single layer size
  int max_depth = 64;                                   ///< JSON nesting
};

/// Escapes one JSON-pointer reference token (RFC 6901: "~" -> "~0", "/" -> "~1").
inline std::string pointer_token(const std::string& key) {
  std::string out;
  for (char c : key) {
    if (c == '~') {
      out += "~0";
    } else if (c == '/') {
      out += "~1";
    } else {
      out += c;
    }
  }
  return out;
}

/// `base` + "/" + escaped `key`.
inline std::string child_path(const std::string& base, const std::string& key) {
  return base + "/" + pointer_token(key);
}
inline std::string child_path(const std::string& base, std::size_t index) {
  return base + "/" + std::to_string(index);
}

/// The JSON type of `j` in words ("a string", "an array of 3", ...), for error messages.
inline std::string describe(const Json& j) {
  switch (j.type()) {
    case Json::value_t::null: return "null";
    case Json::value_t::boolean: return j.get<bool>() ? "true" : "false";
    case Json::value_t::number_integer: return std::to_string(j.get<std::int64_t>());
    case Json::value_t::number_unsigned: return std::to_string(j.get<std::uint64_t>());
    case Json::value_t::number_float: {
      const double v = j.get<double>();
      if (std::isnan(v)) return "nan";
      if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
      return Json(v).dump();
    }
    case Json::value_t::string: {
      std::string s = j.get_ref<const std::string&>();
      if (s.size() > 40) s = s.substr(0, 40) + "...";
      return Json(s).dump(-1, ' ', false, Json::error_handler_t::replace);
    }
    case Json::value_t::array: return "an array of " + std::to_string(j.size());
    case Json::value_t::object: return "an object";
    case Json::value_t::binary:
      return "binary data of " + std::to_string(j.get_binary().size()) + " bytes";
    case Json::value_t::discarded: return "nothing";
  }
  return "unknown";
}

namespace detail {

// SAX handler that builds the DOM (through nlohmann's own DOM builder, exceptions off),
// bounds the nesting depth and keeps the parser's message on failure.
class BoundedDomSax {
 public:
  using number_integer_t = Json::number_integer_t;
  using number_unsigned_t = Json::number_unsigned_t;
  using number_float_t = Json::number_float_t;
  using string_t = Json::string_t;
  using binary_t = Json::binary_t;

  BoundedDomSax(Json& root, int max_depth) : dom_(root, false), max_depth_(max_depth) {}

  bool null() { return dom_.null(); }
  bool boolean(bool v) { return dom_.boolean(v); }
  bool number_integer(number_integer_t v) { return dom_.number_integer(v); }
  bool number_unsigned(number_unsigned_t v) { return dom_.number_unsigned(v); }
  bool number_float(number_float_t v, const string_t& s) { return dom_.number_float(v, s); }
  bool string(string_t& v) { return dom_.string(v); }
  bool binary(binary_t& v) { return dom_.binary(v); }
  bool key(string_t& v) { return dom_.key(v); }
  bool start_object(std::size_t /*declared size: never trusted*/) {
    if (!enter()) return false;
    return dom_.start_object(static_cast<std::size_t>(-1));
  }
  bool end_object() {
    --depth_;
    return dom_.end_object();
  }
  bool start_array(std::size_t /*declared size: never trusted*/) {
    if (!enter()) return false;
    return dom_.start_array(static_cast<std::size_t>(-1));
  }
  bool end_array() {
    --depth_;
    return dom_.end_array();
  }
  template <class Exception>
  bool parse_error(std::size_t position, const std::string& /*last_token*/, const Exception& ex) {
    if (message_.empty()) {
      message_ = ex.what();
      position_ = position;
    }
    return false;
  }

  const std::string& message() const noexcept { return message_; }
  std::size_t position() const noexcept { return position_; }
  bool failed() const noexcept { return !message_.empty(); }

 private:
  bool enter() {
    if (++depth_ > max_depth_) {
      message_ = "nesting deeper than " + std::to_string(max_depth_) + " levels";
      return false;
    }
    return true;
  }

  nlohmann::detail::json_sax_dom_parser<Json> dom_;
  int max_depth_;
  int depth_ = 0;
  std::string message_;
  std::size_t position_ = 0;
};

// An error about a whole file (no JSON path).
inline Error file_error(const std::string& file, ErrorCode code, std::string expected,
                        std::string found, std::string detail) {
  Error e = make_error(code, {}, std::move(expected), std::move(found), std::move(detail));
  e.file = file;
  return e;
}

inline bool is_json_space(std::uint8_t c) {
  return c == ' ' || c == '\t' || c == '\n' || c == '\r';
}

}  // namespace detail

/// Parses a buffer holding JSON text or MessagePack (detected from the first byte: '{' after
/// optional white space is JSON, a MessagePack map header is MessagePack). `name` is used in
/// error messages. Never throws.
inline Result<Json> parse_document(const std::uint8_t* data, std::size_t size,
                                   const std::string& name, const LoadOptions& opt = {}) {
  auto fail = [&name](ErrorCode code, std::string expected, std::string found,
                      std::string detail = {}) {
    return detail::file_error(name, code, std::move(expected), std::move(found), std::move(detail));
  };
  if (size > opt.max_file_bytes)
    return fail(ErrorCode::TooLarge, "at most " + std::to_string(opt.max_file_bytes) + " bytes",
                std::to_string(size) + " bytes");
  std::size_t first = 0;
  while (first < size && detail::is_json_space(data[first])) ++first;
  if (first == size)
    return fail(ErrorCode::Parse, "a JSON or MessagePack document", "an empty file");
  const std::uint8_t c = data[first];
  const bool is_json = c == '{';
  const bool is_msgpack = (c >= 0x80 && c <= 0x8f) || c == 0xde || c == 0xdf;
  if (!is_json && !is_msgpack) {
    char hex[8];
    std::snprintf(hex, sizeof hex, "0x%02x", static_cast<unsigned>(c));
    return fail(ErrorCode::Format, "a JSON object or a MessagePack map",
                std::string("a document starting with byte ") + hex);
  }
  Json root;
  detail::BoundedDomSax sax(root, opt.max_depth);
  const std::uint8_t* begin = data + (is_json ? 0 : first);
  const std::uint8_t* end = data + size;
  const bool ok = Json::sax_parse(
      begin, end, &sax, is_json ? Json::input_format_t::json : Json::input_format_t::msgpack,
      /*strict=*/true);
  if (!ok || sax.failed()) {
    return fail(ErrorCode::Parse, is_json ? "valid JSON" : "valid MessagePack",
                "malformed or truncated data",
                sax.message().empty() ? std::string("parser stopped") : sax.message());
  }
  return root;
}

/// Reads and parses the file at `path` (see `parse_document`). The size is checked before any
/// byte is read.
inline Result<Json> read_document(const std::string& path, const LoadOptions& opt = {}) {
  auto fail = [&path](ErrorCode code, std::string expected, std::string found,
                      std::string detail = {}) {
    return detail::file_error(path, code, std::move(expected), std::move(found), std::move(detail));
  };
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) return fail(ErrorCode::Io, {}, {}, std::strerror(errno));
  const std::streamoff end = in.tellg();
  if (end < 0) return fail(ErrorCode::Io, {}, {}, "cannot determine the file size");
  const auto size = static_cast<std::uint64_t>(end);
  if (size > opt.max_file_bytes)
    return fail(ErrorCode::TooLarge, "at most " + std::to_string(opt.max_file_bytes) + " bytes",
                std::to_string(size) + " bytes");
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(size));
  in.seekg(0);
  if (size > 0 &&
      !in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(size)))
    return fail(ErrorCode::Io, {}, {}, "read failed");
  return parse_document(bytes.data(), bytes.size(), path, opt);
}

}  // namespace cmoe::io
