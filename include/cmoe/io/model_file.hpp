// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Versioned model files. A file holds one model:
///
///     {
///       "format": "cmoe.model",
///       "version": 1,
///       "kind": "mlp",                      // which ModelFormat reads it
///       "config": {...},                    // the architecture: everything but the tensors
///       "metadata": {...},                  // optional, free-form (provenance, notes)
///       "tensors": {"0.weight": {...}, ...} // every tensor the model has, named as its
///     }                                     // PyTorch state_dict would name it
///
/// encoded as JSON text (".json") or MessagePack (any other extension; tensor data as raw
/// bytes). Loading is strict: a missing or unknown field or tensor, a wrong shape, a non-finite
/// value, a wrong format, kind or version, a truncated or malformed file each give an `Error`
/// naming the file, the JSON pointer, what was expected and what was found. Loading never
/// throws and never allocates from sizes in the file before bounding them (`LoadOptions`);
/// the model is built from its validated config, then filled.
///
/// A model type takes part by specialising `ModelFormat<Model>`:
///
///     template <> struct ModelFormat<MyModel> {
///       static constexpr const char* kind = "my_model";
///       static Json config(const MyModel&);                      // the architecture
///       static Result<MyModel> from_config(const Json& config, const std::string& path,
///                                          const LoadOptions&);  // zero tensors, final shapes
///     };
///
/// and by having `visit` (see nn/parameters.hpp) name its tensors.

#include "cmoe/core/status.hpp"
#include "cmoe/io/document.hpp"
#include "cmoe/io/fields.hpp"
#include "cmoe/io/tensor.hpp"
#include "cmoe/nn/parameters.hpp"

#include <cstdint>  // uint8_t
#include <fstream>  // ofstream
#include <string>   // string
#include <vector>   // vector

namespace cmoe::io {

/// The `format` field of every model file.
inline constexpr const char* kFormatName = "cmoe.model";
/// The format version this build writes and reads.
inline constexpr int kFormatVersion = 1;

/// Specialised per model type (see the file comment).
template <class Model>
struct ModelFormat;

/// The encoding a path's extension selects: ".json" is JSON, anything else MessagePack.
inline Encoding encoding_for_path(const std::string& path) {
  const std::string ext = ".json";
  const bool json =
      path.size() >= ext.size() && path.compare(path.size() - ext.size(), ext.size(), ext) == 0;
  return json ? Encoding::Json : Encoding::MessagePack;
}

namespace detail {

// Indents every line after the first of `text` by `n` spaces.
inline std::string indent_tail(const std::string& text, int n) {
  std::string out;
  for (char c : text) {
    out += c;
    if (c == '\n') out.append(static_cast<std::size_t>(n), ' ');
  }
  return out;
}

// Adds the file name to an error that does not have one yet.
inline Error in_file(Error e, const std::string& file) {
  if (e.file.empty()) e.file = file;
  return e;
}

}  // namespace detail

/// Encodes `model` (with optional free-form `metadata`, an object) as file bytes.
/// Fails with NonFinite if a tensor holds NaN or Inf.
template <class Model>
Result<std::vector<std::uint8_t>> encode_model(const Model& model, Encoding encoding,
                                               const Json& metadata = Json::object()) {
  using Format = ModelFormat<Model>;
  const auto views = tensors(model);
  for (const auto& v : views)
    if (Status s = check_finite(v, child_path("/tensors", v.name)); !s) return s.error();
  if (!metadata.is_object())
    return make_error(ErrorCode::WrongType, "/metadata", "an object", describe(metadata));
  const Json config = Format::config(model);
  if (encoding == Encoding::MessagePack) {
    Json doc = Json::object();
    doc["format"] = kFormatName;
    doc["version"] = kFormatVersion;
    doc["kind"] = Format::kind;
    doc["config"] = config;
    if (!metadata.empty()) doc["metadata"] = metadata;
    Json ts = Json::object();
    for (const auto& v : views) ts[v.name] = tensor_binary_json(v);
    doc["tensors"] = std::move(ts);
    return Json::to_msgpack(doc);
  }
  // JSON text: header and config indented, one tensor per line
  auto dump = [](const Json& j) { return j.dump(2, ' ', false, Json::error_handler_t::replace); };
  std::string text = "{\n";
  text += "  \"format\": " + Json(kFormatName).dump() + ",\n";
  text += "  \"version\": " + std::to_string(kFormatVersion) + ",\n";
  text += "  \"kind\": " + Json(Format::kind).dump() + ",\n";
  text += "  \"config\": " + detail::indent_tail(dump(config), 2) + ",\n";
  if (!metadata.empty())
    text += "  \"metadata\": " + detail::indent_tail(dump(metadata), 2) + ",\n";
  text += "  \"tensors\": {";
  for (std::size_t i = 0; i < views.size(); ++i) {
    text += i ? ",\n    " : "\n    ";
    text += Json(views[i].name).dump() + ": ";
    append_tensor_json(text, views[i]);
  }
  text += views.empty() ? "}\n}\n" : "\n  }\n}\n";
  return std::vector<std::uint8_t>(text.begin(), text.end());
}

/// Writes `model` to `path` (encoding from the extension unless given).
template <class Model>
Status save_model(const Model& model, const std::string& path, Encoding encoding = Encoding::Auto,
                  const Json& metadata = Json::object()) {
  if (encoding == Encoding::Auto) encoding = encoding_for_path(path);
  auto bytes = encode_model(model, encoding, metadata);
  if (!bytes) return detail::in_file(bytes.error(), path);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out)
    return detail::in_file(make_error(ErrorCode::Io, {}, {}, {}, "cannot open for writing"), path);
  out.write(reinterpret_cast<const char*>(bytes.value().data()),
            static_cast<std::streamsize>(bytes.value().size()));
  out.close();
  if (!out) return detail::in_file(make_error(ErrorCode::Io, {}, {}, {}, "write failed"), path);
  return {};
}

/// Checks the header of a parsed model document against `kind` (format, version, kind, known
/// top-level fields). `name` goes into error messages.
inline Status check_header(const Json& doc, const std::string& kind, const std::string& name) {
  auto err = [&name](Error e) { return detail::in_file(std::move(e), name); };
  if (Status s = expect_object(doc, ""); !s) return err(s.error());
  // the format field first: a file of another kind is told so before anything else
  auto fmt = require_field(doc, "", "format");
  if (!fmt)
    return err(make_error(ErrorCode::Format, "/format", std::string("\"") + kFormatName + "\"",
                          "nothing", "not a cmoe model file"));
  if (!fmt.value()->is_string() || fmt.value()->get_ref<const std::string&>() != kFormatName)
    return err(make_error(ErrorCode::Format, "/format", std::string("\"") + kFormatName + "\"",
                          describe(*fmt.value()), "not a cmoe model file"));
  if (Status s =
          check_keys(doc, "", {"format", "version", "kind", "config", "metadata", "tensors"});
      !s)
    return err(s.error());
  auto ver = require_field(doc, "", "version");
  if (!ver) return err(ver.error());
  if (!ver.value()->is_number_integer() || ver.value()->get<std::int64_t>() != kFormatVersion)
    return err(make_error(ErrorCode::Version, "/version", std::to_string(kFormatVersion),
                          describe(*ver.value()),
                          "this build reads version " + std::to_string(kFormatVersion)));
  auto k = require_field(doc, "", "kind");
  if (!k) return err(k.error());
  if (!k.value()->is_string() || k.value()->get_ref<const std::string&>() != kind)
    return err(make_error(ErrorCode::Format, "/kind", "\"" + kind + "\"", describe(*k.value()),
                          "a file of another model kind"));
  if (const Json* md = find_field(doc, "metadata"); md != nullptr && !md->is_object())
    return err(make_error(ErrorCode::WrongType, "/metadata", "an object", describe(*md)));
  return {};
}

/// Builds a model from a parsed document: header, config, then every tensor.
template <class Model>
Result<Model> model_from_document(const Json& doc, const std::string& name,
                                  const LoadOptions& opt = {}) {
  using Format = ModelFormat<Model>;
  auto err = [&name](Error e) { return detail::in_file(std::move(e), name); };
  if (Status s = check_header(doc, Format::kind, name); !s) return s.error();
  auto cfg = require_field(doc, "", "config");
  if (!cfg) return err(cfg.error());
  if (Status s = expect_object(*cfg.value(), "/config"); !s) return err(s.error());
  Result<Model> built = Format::from_config(*cfg.value(), "/config", opt);
  if (!built) return err(built.error());
  Model model = std::move(built).value();

  auto ts = require_field(doc, "", "tensors");
  if (!ts) return err(ts.error());
  const Json& tensors_json = *ts.value();
  if (Status s = expect_object(tensors_json, "/tensors"); !s) return err(s.error());
  const auto views = tensors(model);
  for (const auto& v : views) {
    const Json* t = find_field(tensors_json, v.name);
    if (t == nullptr)
      return err(make_error(ErrorCode::MissingTensor, child_path("/tensors", v.name),
                            "tensor \"" + v.name + "\" of shape " + detail::shape_string(v),
                            "nothing"));
    if (Status s = read_tensor(*t, child_path("/tensors", v.name), v, opt); !s)
      return err(s.error());
  }
  if (tensors_json.size() != views.size()) {
    for (auto it = tensors_json.begin(); it != tensors_json.end(); ++it) {
      bool known = false;
      for (const auto& v : views) known = known || v.name == it.key();
      if (!known)
        return err(
            make_error(ErrorCode::UnknownTensor, child_path("/tensors", it.key()),
                       std::to_string(views.size()) + " tensors of a \"" + Format::kind + "\"",
                       "\"" + it.key() + "\""));
    }
  }
  return model;
}

/// Loads a model from bytes in memory (JSON or MessagePack). `name` goes into error messages.
template <class Model>
Result<Model> load_model_from_memory(const void* data, std::size_t size,
                                     const std::string& name = "<memory>",
                                     const LoadOptions& opt = {}) {
  auto doc = parse_document(static_cast<const std::uint8_t*>(data), size, name, opt);
  if (!doc) return doc.error();
  return model_from_document<Model>(doc.value(), name, opt);
}

/// Loads a model from a file (JSON or MessagePack, detected from its content).
template <class Model>
Result<Model> load_model(const std::string& path, const LoadOptions& opt = {}) {
  auto doc = read_document(path, opt);
  if (!doc) return doc.error();
  return model_from_document<Model>(doc.value(), path, opt);
}

/// The free-form metadata object of a model file (empty when it has none).
inline Result<Json> read_metadata(const std::string& path, const LoadOptions& opt = {}) {
  auto doc = read_document(path, opt);
  if (!doc) return doc.error();
  if (!doc.value().is_object())
    return detail::in_file(make_error(ErrorCode::WrongType, "", "an object", describe(doc.value())),
                           path);
  const Json* md = find_field(doc.value(), "metadata");
  if (md == nullptr) return Json::object();
  if (!md->is_object())
    return detail::in_file(
        make_error(ErrorCode::WrongType, "/metadata", "an object", describe(*md)), path);
  return *md;
}

}  // namespace cmoe::io
