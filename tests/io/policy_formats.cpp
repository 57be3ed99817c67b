// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/io/policy_formats.hpp"

#include <doctest/doctest.h>

#include <cstring>
#include <functional>

using namespace cmoe;
using cmoe::io::Json;

TEST_CASE("every variant round-trips through a model file bit for bit") {
  for (PolicyVariant v : {PolicyVariant::CMoE, PolicyVariant::VanillaMoE, PolicyVariant::Base}) {
    INFO("variant " << std::string(to_string(v)));
    Rng rng(1);
    const ActorCritic<float> m = make_actor_critic<float>(official_config(v), rng);
    auto bytes = io::encode_model(m, io::Encoding::MessagePack);
    REQUIRE(bytes.ok());
    auto back =
        io::load_model_from_memory<ActorCritic<float>>(bytes.value().data(), bytes.value().size());
    REQUIRE_MESSAGE(back.ok(), back.error().message());
    CHECK(back.value().config.variant == v);
    const auto a = tensors(m);
    const auto b = tensors(back.value());
    REQUIRE(a.size() == b.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
      CHECK(a[i].name == b[i].name);
      CHECK(std::memcmp(a[i].data, b[i].data,
                        sizeof(float) * static_cast<std::size_t>(a[i].size())) == 0);
    }
  }
}

TEST_CASE(
    "the config carries the observation layout, and a file whose layout disagrees is refused") {
  const Json j = io::actor_critic_config_json(official_config());
  CHECK(j["layout"]["actor"][1]["offset"] == 450);
  CHECK(j["layout"]["critic"][3]["name"] == "heights");
  CHECK(j["layout"]["policy_input"][4]["name"] == "terrain_latent");
  auto ok = io::read_actor_critic_config(j, "/config");
  REQUIRE(ok.ok());
  CHECK(ok.value().n_experts == 5);

  struct Bad {
    const char* what;
    std::function<void(Json&)> edit;
    ErrorCode code;
    const char* path;
  };
  const std::vector<Bad> bad = {
      {"layout disagrees", [](Json& c) { c["layout"]["actor"][1]["offset"] = 449; },
       ErrorCode::InvalidArgument, "/config/layout"},
      {"unknown variant", [](Json& c) { c["variant"] = "moe_plus"; }, ErrorCode::OutOfRange,
       "/config/variant"},
      {"history does not fit the estimator", [](Json& c) { c["observation"]["history"] = 9; },
       ErrorCode::InvalidArgument, "/config/state_estimator/n_input"},
      {"terrain estimator on a vanilla_moe",
       [](Json& c) {
         c["variant"] = "vanilla_moe";
         c.erase("contrastive");
       },
       ErrorCode::UnknownField, "/config/terrain_estimator"},
      {"gate on a base",
       [](Json& c) {
         c["variant"] = "base";
         c.erase("contrastive");
         c["n_experts"] = 1;
       },
       ErrorCode::UnknownField, "/config/gate_hidden"},
      {"missing contrastive sizes", [](Json& c) { c.erase("contrastive"); },
       ErrorCode::MissingField, "/config/contrastive"},
      {"zero-width layer", [](Json& c) { c["actor_hidden"][1] = 0; }, ErrorCode::OutOfRange,
       "/config/actor_hidden/1"},
      {"huge experts",
       [](Json& c) {
         c["actor_hidden"] = {16000000, 16000000};
         c.erase("layout");
       },
       ErrorCode::TooLarge, "/config"},
      {"negative std", [](Json& c) { c["init_std"] = -1.0; }, ErrorCode::OutOfRange,
       "/config/init_std"},
      {"scale as text", [](Json& c) { c["observation"]["height_scale"] = "5"; },
       ErrorCode::WrongType, "/config/observation/height_scale"},
  };
  for (const auto& b : bad) {
    INFO("case " << b.what);
    Json c = j;
    b.edit(c);
    auto r = io::read_actor_critic_config(c, "/config");
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == b.code);
    CHECK(r.error().path == b.path);
  }
}
