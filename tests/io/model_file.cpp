// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/io.hpp"
#include "cmoe/nn/mlp.hpp"

#include <doctest/doctest.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

using namespace cmoe;
using cmoe::io::Json;

namespace {

std::string temp_path(const std::string& name) {
  return std::string(CMOE_TEST_TMP_DIR) + "/" + name;
}

template <class S>
Mlp<S> sample_mlp(std::uint64_t seed = 1) {
  Rng rng(seed);
  return make_mlp<S>({6, 5, 3}, Activation::ELU, rng, Activation::Tanh);
}

// A valid JSON model document of a {6, 5, 3} float Mlp, to be corrupted by the table below.
Json valid_doc() {
  auto bytes = io::encode_model(sample_mlp<float>(), io::Encoding::Json);
  REQUIRE(bytes.ok());
  return Json::parse(bytes.value().begin(), bytes.value().end());
}

template <class S>
bool bitwise_equal(const Mlp<S>& a, const Mlp<S>& b) {
  if (a.dims() != b.dims() || a.hidden != b.hidden || a.output != b.output) return false;
  for (std::size_t k = 0; k < a.layers.size(); ++k) {
    if (std::memcmp(a.layers[k].W.data(), b.layers[k].W.data(), sizeof(S) * a.layers[k].W.size()) !=
        0)
      return false;
    if (std::memcmp(a.layers[k].b.data(), b.layers[k].b.data(), sizeof(S) * a.layers[k].b.size()) !=
        0)
      return false;
  }
  return true;
}

}  // namespace

TEST_CASE_TEMPLATE("save then load gives identical bits and identical outputs", S, float, double) {
  Rng rng(3);
  // values that stress the shortest-decimal writer: tiny, huge, negative zero, subnormal-adjacent
  Mlp<S> m = make_mlp<S>({10, 16, 4}, Activation::ELU, rng);
  m.layers[0].W(0, 0) = S(1e-30);
  m.layers[0].W(1, 0) = S(-3.0e30);
  m.layers[0].W(2, 0) = S(-0.0);
  m.layers[0].W(3, 0) = std::numeric_limits<S>::min();
  m.layers[0].W(4, 0) = S(0.1);
  for (const std::string file : {"roundtrip.json", "roundtrip.msgpack"}) {
    CAPTURE(file);
    const std::string path = temp_path(file);
    REQUIRE(io::save_model(m, path).ok());
    auto loaded = io::load_model<Mlp<S>>(path);
    REQUIRE_MESSAGE(loaded.ok(), loaded.error().message());
    CHECK(bitwise_equal(m, loaded.value()));
    Matrix<S> x(10, 3);
    fill_normal(rng, x);
    auto ws1 = make_workspace(m, 3);
    auto ws2 = make_workspace(loaded.value(), 3);
    const Matrix<S> y1 = forward(m, ws1, x);
    const Matrix<S> y2 = forward(loaded.value(), ws2, x);
    CHECK(y1 == y2);
  }
}

TEST_CASE("encodings: JSON text is readable, MessagePack carries raw bytes") {
  const Mlp<float> m = sample_mlp<float>();
  auto js = io::encode_model(m, io::Encoding::Json);
  auto mp = io::encode_model(m, io::Encoding::MessagePack);
  REQUIRE(js.ok());
  REQUIRE(mp.ok());
  const Json doc_js = Json::parse(js.value().begin(), js.value().end());
  const Json doc_mp = Json::from_msgpack(mp.value());
  CHECK(doc_js["format"] == "cmoe.model");
  CHECK(doc_js["kind"] == "mlp");
  CHECK(doc_js["tensors"]["0.weight"]["shape"] == Json::array({5, 6}));
  CHECK(doc_js["tensors"]["0.weight"]["data"].is_array());
  CHECK(doc_mp["tensors"]["0.weight"]["data"].is_binary());
  CHECK(doc_mp["tensors"]["0.weight"]["data"].get_binary().size() == 5 * 6 * 4);
  // row-major data: element (0, 1) of W is the second number
  CHECK(doc_js["tensors"]["0.weight"]["data"][1].get<float>() == m.layers[0].W(0, 1));
  CHECK(io::encoding_for_path("a/b.json") == io::Encoding::Json);
  CHECK(io::encoding_for_path("policy.cmoe") == io::Encoding::MessagePack);
}

TEST_CASE("metadata is stored and read back and other kinds load too") {
  const std::string path = temp_path("meta.json");
  Json md = {{"trained_by", "cmoe tests"}, {"iterations", 3}};
  REQUIRE(io::save_model(sample_mlp<float>(), path, io::Encoding::Auto, md).ok());
  auto back = io::read_metadata(path);
  REQUIRE(back.ok());
  CHECK(back.value() == md);

  Linear<double> lin(3, 2);
  lin.W << 1, 2, 3, 4, 5, 6;
  lin.b << -1, 1;
  REQUIRE(io::save_model(lin, temp_path("lin.msgpack")).ok());
  auto lin2 = io::load_model<Linear<double>>(temp_path("lin.msgpack"));
  REQUIRE(lin2.ok());
  CHECK(lin2.value().W == lin.W);

  EmpiricalNormalizer<float> nz(4, 0.02, 100);
  Matrix<float> batch = Matrix<float>::Random(4, 9);
  update(nz, batch);
  REQUIRE(io::save_model(nz, temp_path("nz.json")).ok());
  auto nz2 = io::load_model<EmpiricalNormalizer<float>>(temp_path("nz.json"));
  REQUIRE(nz2.ok());
  CHECK(nz2.value().count == 9);
  CHECK(nz2.value().until == 100);
  CHECK(nz2.value().mean == nz.mean);
}

TEST_CASE("float64 data load into a float model but a float model refuses values beyond float") {
  Json doc = valid_doc();
  const Mlp<double> md = sample_mlp<double>();
  auto bytes = io::encode_model(md, io::Encoding::Json);
  REQUIRE(bytes.ok());
  auto asfloat = io::load_model_from_memory<Mlp<float>>(bytes.value().data(), bytes.value().size());
  REQUIRE(asfloat.ok());
  CHECK(asfloat.value().layers[1].W(2, 3) == static_cast<float>(md.layers[1].W(2, 3)));

  doc["tensors"]["2.bias"]["data"][1] = 1e300;
  const std::string text = doc.dump();
  auto r = io::load_model_from_memory<Mlp<float>>(text.data(), text.size(), "big.json");
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::OutOfRange);
  CHECK(r.error().path == "/tensors/2.bias/data/1");
  auto rd = io::load_model_from_memory<Mlp<double>>(text.data(), text.size(), "big.json");
  CHECK(rd.ok());
}

TEST_CASE("saving refuses non-finite tensors") {
  Mlp<float> m = sample_mlp<float>();
  m.layers[1].b(2) = std::numeric_limits<float>::infinity();
  const Status s = io::save_model(m, temp_path("inf.json"));
  REQUIRE_FALSE(s.ok());
  CHECK(s.error().code == ErrorCode::NonFinite);
  CHECK(s.error().path == "/tensors/2.bias");
}

namespace {

struct BadCase {
  const char* what;
  std::function<std::vector<std::uint8_t>()> bytes;  // the file's content
  ErrorCode code;
  const char* path;  // expected JSON pointer ("" when the error is about the whole file)
};

std::vector<std::uint8_t> text_bytes(const std::string& s) {
  return {s.begin(), s.end()};
}

std::vector<std::uint8_t> edited(const std::function<void(Json&)>& edit) {
  Json d = valid_doc();
  edit(d);
  return text_bytes(d.dump());
}

std::vector<std::uint8_t> edited_msgpack(const std::function<void(Json&)>& edit) {
  auto mp = io::encode_model(sample_mlp<float>(), io::Encoding::MessagePack);
  REQUIRE(mp.ok());
  Json d = Json::from_msgpack(mp.value());
  edit(d);
  return Json::to_msgpack(d);
}

}  // namespace

TEST_CASE("malformed files are each rejected with a precise error") {
  const std::vector<BadCase> cases = {
      {"empty file", [] { return text_bytes(""); }, ErrorCode::Parse, ""},
      {"white space only", [] { return text_bytes("  \n\t "); }, ErrorCode::Parse, ""},
      {"not JSON nor MessagePack", [] { return text_bytes("PK\x03\x04 zip archive"); },
       ErrorCode::Format, ""},
      {"a JSON array at top level", [] { return text_bytes("[1, 2, 3]"); }, ErrorCode::Format, ""},
      {"truncated JSON",
       [] {
         auto b = text_bytes(valid_doc().dump());
         b.resize(b.size() / 2);
         return b;
       },
       ErrorCode::Parse, ""},
      {"truncated MessagePack",
       [] {
         auto mp = io::encode_model(sample_mlp<float>(), io::Encoding::MessagePack).value();
         mp.resize(mp.size() - 7);
         return mp;
       },
       ErrorCode::Parse, ""},
      {"trailing garbage", [] { return text_bytes(valid_doc().dump() + " }"); }, ErrorCode::Parse,
       ""},
      {"deep nesting",
       [] { return text_bytes("{\"a\":" + std::string(200, '[') + std::string(200, ']') + "}"); },
       ErrorCode::Parse, ""},
      {"wrong format name", [] { return edited([](Json& d) { d["format"] = "onnx"; }); },
       ErrorCode::Format, "/format"},
      {"missing format", [] { return edited([](Json& d) { d.erase("format"); }); },
       ErrorCode::Format, "/format"},
      {"future version", [] { return edited([](Json& d) { d["version"] = 2; }); },
       ErrorCode::Version, "/version"},
      {"version as a string", [] { return edited([](Json& d) { d["version"] = "1"; }); },
       ErrorCode::Version, "/version"},
      {"other model kind", [] { return edited([](Json& d) { d["kind"] = "gru"; }); },
       ErrorCode::Format, "/kind"},
      {"unknown top-level field", [] { return edited([](Json& d) { d["weights"] = 1; }); },
       ErrorCode::UnknownField, "/weights"},
      {"missing config", [] { return edited([](Json& d) { d.erase("config"); }); },
       ErrorCode::MissingField, "/config"},
      {"metadata not an object", [] { return edited([](Json& d) { d["metadata"] = 3; }); },
       ErrorCode::WrongType, "/metadata"},
      {"unknown config field", [] { return edited([](Json& d) { d["config"]["dropout"] = 0.1; }); },
       ErrorCode::UnknownField, "/config/dropout"},
      {"unknown activation",
       [] { return edited([](Json& d) { d["config"]["hidden_activation"] = "gelu"; }); },
       ErrorCode::OutOfRange, "/config/hidden_activation"},
      {"negative layer size", [] { return edited([](Json& d) { d["config"]["dims"][1] = -5; }); },
       ErrorCode::OutOfRange, "/config/dims/1"},
      {"fractional layer size",
       [] { return edited([](Json& d) { d["config"]["dims"][1] = 5.5; }); }, ErrorCode::WrongType,
       "/config/dims/1"},
      {"hostile layer size",
       [] { return edited([](Json& d) { d["config"]["dims"][1] = 4000000000LL; }); },
       ErrorCode::OutOfRange, "/config/dims/1"},
      {"hostile parameter count",
       [] { return edited([](Json& d) {
              d["config"]["dims"] = {16000000, 16000000};
            }); },
       ErrorCode::TooLarge, "/config/dims"},
      {"missing tensor", [] { return edited([](Json& d) { d["tensors"].erase("2.weight"); }); },
       ErrorCode::MissingTensor, "/tensors/2.weight"},
      {"unknown tensor",
       [] { return edited([](Json& d) { d["tensors"]["4.weight"] = d["tensors"]["2.weight"]; }); },
       ErrorCode::UnknownTensor, "/tensors/4.weight"},
      {"transposed shape",
       [] { return edited([](Json& d) {
              d["tensors"]["0.weight"]["shape"] = {6, 5};
            }); },
       ErrorCode::ShapeMismatch, "/tensors/0.weight/shape"},
      {"rank-2 bias",
       [] { return edited([](Json& d) {
              d["tensors"]["0.bias"]["shape"] = {5, 1};
            }); },
       ErrorCode::ShapeMismatch, "/tensors/0.bias/shape"},
      {"shape product overflow",
       [] {
         return edited([](Json& d) { d["tensors"]["0.weight"]["shape"] = {1LL << 40, 1LL << 40}; });
       },
       ErrorCode::OutOfRange, "/tensors/0.weight/shape/0"},
      {"shape product too large",
       [] {
         return edited([](Json& d) { d["tensors"]["0.weight"]["shape"] = {1LL << 20, 1LL << 20}; });
       },
       ErrorCode::TooLarge, "/tensors/0.weight/shape"},
      {"data one value short",
       [] { return edited([](Json& d) { d["tensors"]["0.weight"]["data"].erase(0); }); },
       ErrorCode::SizeMismatch, "/tensors/0.weight/data"},
      {"NaN written as null",
       [] { return edited([](Json& d) { d["tensors"]["2.weight"]["data"][3] = nullptr; }); },
       ErrorCode::WrongType, "/tensors/2.weight/data/3"},
      {"number as a string",
       [] { return edited([](Json& d) { d["tensors"]["2.weight"]["data"][0] = "0.5"; }); },
       ErrorCode::WrongType, "/tensors/2.weight/data/0"},
      {"unknown dtype",
       [] { return edited([](Json& d) { d["tensors"]["0.bias"]["dtype"] = "int8"; }); },
       ErrorCode::OutOfRange, "/tensors/0.bias/dtype"},
      {"extra tensor field",
       [] { return edited([](Json& d) { d["tensors"]["0.bias"]["requires_grad"] = true; }); },
       ErrorCode::UnknownField, "/tensors/0.bias/requires_grad"},
      {"Inf in MessagePack",
       [] {
         return edited_msgpack([](Json& d) {
           d["tensors"]["0.bias"]["data"] =
               Json::array({1.0, 2.0, std::numeric_limits<double>::infinity(), 4.0, 5.0});
         });
       },
       ErrorCode::NonFinite, "/tensors/0.bias/data/2"},
      {"NaN bytes in MessagePack",
       [] {
         return edited_msgpack([](Json& d) {
           auto& bin = d["tensors"]["0.bias"]["data"].get_binary();
           const float nan = std::numeric_limits<float>::quiet_NaN();
           std::memcpy(bin.data() + 4, &nan, 4);
         });
       },
       ErrorCode::NonFinite, "/tensors/0.bias/data/1"},
      {"binary data of the wrong length",
       [] {
         return edited_msgpack(
             [](Json& d) { d["tensors"]["0.bias"]["data"].get_binary().resize(19); });
       },
       ErrorCode::SizeMismatch, "/tensors/0.bias/data"},
      {"MessagePack bin header claiming 4 GB",
       [] {
         auto mp = io::encode_model(sample_mlp<float>(), io::Encoding::MessagePack).value();
         // "2.weight" is the only tensor with 60 bytes of data (3 x 5 floats): find its
         // key "data" followed by a bin8 header (0xc4, 60) and make that a bin32 header
         // claiming 0xffffffff bytes
         const std::uint8_t key[] = {0xa4, 'd', 'a', 't', 'a', 0xc4, 60};
         for (std::size_t i = 0; i + sizeof key <= mp.size(); ++i) {
           if (std::memcmp(mp.data() + i, key, sizeof key) == 0) {
             std::vector<std::uint8_t> out(mp.begin(),
                                           mp.begin() + static_cast<std::ptrdiff_t>(i + 5));
             for (std::uint8_t b : {0xc6, 0xff, 0xff, 0xff, 0xff}) out.push_back(b);
             out.insert(out.end(), mp.begin() + static_cast<std::ptrdiff_t>(i + 7), mp.end());
             return out;
           }
         }
         FAIL("bin header not found");
         return mp;
       },
       ErrorCode::Parse, ""},
  };
  CHECK(cases.size() >= 10);
  for (const auto& c : cases) {
    INFO("case: " << c.what);
    const auto bytes = c.bytes();
    auto r = io::load_model_from_memory<Mlp<float>>(bytes.data(), bytes.size(), "bad.model");
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == c.code);
    CHECK(r.error().path == c.path);
    CHECK(r.error().file == "bad.model");
    CHECK(r.error().message().find("bad.model") == 0);
  }
}

TEST_CASE("file-level errors: missing file, size bound") {
  auto missing = io::load_model<Mlp<float>>(temp_path("does-not-exist.json"));
  REQUIRE_FALSE(missing.ok());
  CHECK(missing.error().code == ErrorCode::Io);
  CHECK(missing.error().message().find("does-not-exist.json") != std::string::npos);

  const std::string path = temp_path("small.json");
  REQUIRE(io::save_model(sample_mlp<float>(), path).ok());
  io::LoadOptions tight;
  tight.max_file_bytes = 64;
  auto big = io::load_model<Mlp<float>>(path, tight);
  REQUIRE_FALSE(big.ok());
  CHECK(big.error().code == ErrorCode::TooLarge);
}

TEST_CASE("random corruption of a model file never crashes: it loads or says why") {
  const auto mp = io::encode_model(sample_mlp<float>(), io::Encoding::MessagePack).value();
  const auto js = io::encode_model(sample_mlp<float>(), io::Encoding::Json).value();
  Rng rng(2024);
  int rejected = 0, loaded = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    std::vector<std::uint8_t> b = trial % 2 ? mp : js;
    const int edits = 1 + static_cast<int>(rng.uniform_int(4));
    for (int e = 0; e < edits; ++e) {
      const auto pos = static_cast<std::size_t>(rng.uniform_int(b.size()));
      switch (rng.uniform_int(3)) {
        case 0: b[pos] = static_cast<std::uint8_t>(rng.uniform_int(256)); break;
        case 1: b.erase(b.begin() + static_cast<std::ptrdiff_t>(pos)); break;
        default: b.resize(pos); break;
      }
      if (b.empty()) break;
    }
    auto r = io::load_model_from_memory<Mlp<float>>(b.data(), b.size(), "fuzz");
    if (r.ok()) {
      ++loaded;
      for (const auto& t : tensors(r.value())) CHECK(t.flat().allFinite());
    } else {
      ++rejected;
      CHECK_FALSE(r.error().message().empty());
    }
  }
  CHECK(rejected > 2500);
  MESSAGE("corrupted files: " << rejected << " rejected, " << loaded << " still valid");
}
