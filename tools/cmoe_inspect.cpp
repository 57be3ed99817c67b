// SPDX-License-Identifier: BSD-3-Clause
// Prints what a cmoe model file holds: format, version, kind, config, metadata and every tensor
// with its dtype, shape and value range, after the same bounded, non-throwing parse the loaders
// use. Exit status 0 when the file parses as a cmoe model document, 1 otherwise.
//
//     cmoe_inspect <model file>
#include <cmoe/io.hpp>

#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

using cmoe::io::Json;

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: cmoe_inspect <model file>\n");
    return 2;
  }
  auto doc = cmoe::io::read_document(argv[1]);
  if (!doc) {
    std::fprintf(stderr, "%s\n", doc.error().message().c_str());
    return 1;
  }
  const Json& d = doc.value();
  const Json* kind = cmoe::io::find_field(d, "kind");
  if (kind == nullptr || !kind->is_string()) {
    std::fprintf(stderr, "%s: not a cmoe model file (no kind)\n", argv[1]);
    return 1;
  }
  if (cmoe::Status s = cmoe::io::check_header(d, kind->get<std::string>(), argv[1]); !s) {
    std::fprintf(stderr, "%s\n", s.message().c_str());
    return 1;
  }
  auto dump = [](const Json& j) { return j.dump(2, ' ', false, Json::error_handler_t::replace); };
  std::printf("format %s, version %s, kind %s\n", d["format"].get<std::string>().c_str(),
              d["version"].dump().c_str(), kind->get<std::string>().c_str());
  if (const Json* c = cmoe::io::find_field(d, "config"))
    std::printf("config: %s\n", dump(*c).c_str());
  if (const Json* m = cmoe::io::find_field(d, "metadata"))
    std::printf("metadata: %s\n", dump(*m).c_str());
  const Json* ts = cmoe::io::find_field(d, "tensors");
  if (ts == nullptr || !ts->is_object()) {
    std::fprintf(stderr, "%s: no tensors object\n", argv[1]);
    return 1;
  }
  long long total = 0;
  std::printf("%zu tensors:\n", ts->size());
  for (auto it = ts->begin(); it != ts->end(); ++it) {
    const Json& t = it.value();
    const Json* shape = t.is_object() ? cmoe::io::find_field(t, "shape") : nullptr;
    const Json* data = t.is_object() ? cmoe::io::find_field(t, "data") : nullptr;
    const Json* dtype = t.is_object() ? cmoe::io::find_field(t, "dtype") : nullptr;
    long long n = 0;
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    if (data != nullptr && data->is_array()) {
      n = static_cast<long long>(data->size());
      for (const auto& v : *data)
        if (v.is_number()) {
          lo = std::min(lo, v.get<double>());
          hi = std::max(hi, v.get<double>());
        }
    } else if (data != nullptr && data->is_binary()) {
      const bool f64 =
          dtype != nullptr && dtype->is_string() && dtype->get<std::string>() == "float64";
      n = static_cast<long long>(data->get_binary().size() / (f64 ? 8 : 4));
    }
    total += n;
    std::printf("  %-40s %-8s %-14s %9lld values", it.key().c_str(),
                dtype ? dtype->dump().c_str() : "?", shape ? shape->dump().c_str() : "?", n);
    if (lo <= hi) std::printf("  [%.4g, %.4g]", lo, hi);
    std::printf("\n");
  }
  std::printf("%lld values in all\n", total);
  return 0;
}
