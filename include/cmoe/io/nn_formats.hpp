// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Model-file formats of the nn/ types:
///
///     kind "linear":  config {"n_in": 450, "n_out": 128}
///     kind "mlp":     config {"dims": [450, 128, 64, 32], "hidden_activation": "elu",
///                             "output_activation": "elu"}
///     kind "empirical_normalizer":
///                     config {"size": 45, "eps": 0.01, "until": -1, "count": 0}
///
/// `mlp_config` / `read_mlp_config` are the building blocks composite models reuse for their
/// sub-networks.

#include "cmoe/core/status.hpp"
#include "cmoe/io/fields.hpp"
#include "cmoe/io/model_file.hpp"
#include "cmoe/nn/linear.hpp"
#include "cmoe/nn/mlp.hpp"
#include "cmoe/nn/normalizer.hpp"

#include <cstdint>  // int64_t
#include <string>   // string
#include <vector>   // vector

namespace cmoe::io {

/// The architecture of an Mlp as a config object.
template <class S>
Json mlp_config(const Mlp<S>& m) {
  Json j = Json::object();
  Json dims = Json::array();
  for (Index d : m.dims()) dims.push_back(d);
  j["dims"] = std::move(dims);
  j["hidden_activation"] = to_string(m.hidden);
  j["output_activation"] = to_string(m.output);
  return j;
}

/// Reads an activation name at `path`.
inline Result<Activation> read_activation(const Json& j, const std::string& path) {
  auto name = read_string(j, path);
  if (!name) return name.error();
  Activation a = Activation::Identity;
  if (!activation_from_string(name.value().c_str(), a))
    return make_error(ErrorCode::OutOfRange, path, "\"identity\", \"relu\", \"elu\" or \"tanh\"",
                      describe(j));
  return a;
}

/// Builds a zero Mlp from a config object, bounding every size and the parameter count
/// before anything is allocated.
template <class S>
Result<Mlp<S>> read_mlp_config(const Json& j, const std::string& path, const LoadOptions& opt) {
  if (Status s = expect_object(j, path); !s) return s.error();
  if (Status s = check_keys(j, path, {"dims", "hidden_activation", "output_activation"}); !s)
    return s.error();
  auto dims_field = require_field(j, path, "dims");
  if (!dims_field) return dims_field.error();
  const Json& dims_json = *dims_field.value();
  const std::string dims_path = child_path(path, "dims");
  if (!dims_json.is_array() || dims_json.size() < 2 || dims_json.size() > 64)
    return make_error(ErrorCode::WrongType, dims_path, "an array of 2 to 64 layer sizes",
                      describe(dims_json));
  std::vector<Index> dims;
  for (std::size_t k = 0; k < dims_json.size(); ++k) {
    auto d = read_int(dims_json[k], child_path(dims_path, k), 1, opt.max_dim);
    if (!d) return d.error();
    dims.push_back(static_cast<Index>(d.value()));
  }
  // parameter count, bounded before the allocation (each term < 2^48 given max_dim <= 2^24)
  std::int64_t params = 0;
  for (std::size_t k = 0; k + 1 < dims.size(); ++k) {
    params += static_cast<std::int64_t>(dims[k] + 1) * static_cast<std::int64_t>(dims[k + 1]);
    if (params > opt.max_elements)
      return make_error(ErrorCode::TooLarge, dims_path,
                        "at most " + std::to_string(opt.max_elements) + " parameters",
                        "more than that");
  }
  auto hidden = read_field(j, path, "hidden_activation", read_activation);
  if (!hidden) return hidden.error();
  auto output = read_field(j, path, "output_activation", read_activation);
  if (!output) return output.error();
  return Mlp<S>(dims, hidden.value(), output.value());
}

template <class S>
struct ModelFormat<Mlp<S>> {
  static constexpr const char* kind = "mlp";
  static Json config(const Mlp<S>& m) { return mlp_config(m); }
  static Result<Mlp<S>> from_config(const Json& j, const std::string& path,
                                    const LoadOptions& opt) {
    return read_mlp_config<S>(j, path, opt);
  }
};

template <class S>
struct ModelFormat<Linear<S>> {
  static constexpr const char* kind = "linear";
  static Json config(const Linear<S>& m) {
    Json j = Json::object();
    j["n_in"] = m.n_in();
    j["n_out"] = m.n_out();
    return j;
  }
  static Result<Linear<S>> from_config(const Json& j, const std::string& path,
                                       const LoadOptions& opt) {
    if (Status s = check_keys(j, path, {"n_in", "n_out"}); !s) return s.error();
    auto n_in = read_field(j, path, "n_in", read_int, 1, opt.max_dim);
    if (!n_in) return n_in.error();
    auto n_out = read_field(j, path, "n_out", read_int, 1, opt.max_dim);
    if (!n_out) return n_out.error();
    const std::int64_t n[2] = {n_in.value(), n_out.value()};
    if ((n[0] + 1) * n[1] > opt.max_elements)
      return make_error(ErrorCode::TooLarge, path,
                        "at most " + std::to_string(opt.max_elements) + " parameters",
                        std::to_string((n[0] + 1) * n[1]));
    return Linear<S>(static_cast<Index>(n[0]), static_cast<Index>(n[1]));
  }
};

template <class S>
struct ModelFormat<EmpiricalNormalizer<S>> {
  static constexpr const char* kind = "empirical_normalizer";
  static Json config(const EmpiricalNormalizer<S>& m) {
    Json j = Json::object();
    j["size"] = m.size();
    j["eps"] = m.eps;
    j["until"] = m.until;
    j["count"] = m.count;
    return j;
  }
  static Result<EmpiricalNormalizer<S>> from_config(const Json& j, const std::string& path,
                                                    const LoadOptions& opt) {
    if (Status s = check_keys(j, path, {"size", "eps", "until", "count"}); !s) return s.error();
    auto size = read_field(j, path, "size", read_int, 1, opt.max_dim);
    if (!size) return size.error();
    auto eps = read_field(j, path, "eps", read_number, 0.0, 1e6);
    if (!eps) return eps.error();
    auto until = read_field(j, path, "until", read_int, -1, INT64_MAX);
    if (!until) return until.error();
    auto count = read_field(j, path, "count", read_int, 0, INT64_MAX);
    if (!count) return count.error();
    EmpiricalNormalizer<S> nz(static_cast<Index>(size.value()), eps.value(), until.value());
    nz.count = count.value();
    return nz;
  }
};

}  // namespace cmoe::io
