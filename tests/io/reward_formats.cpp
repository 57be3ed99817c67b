// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/io/reward_formats.hpp"

#include <doctest/doctest.h>

#include <fstream>
#include <string>

using namespace cmoe;

TEST_CASE("reward sets round-trip through JSON and files") {
  RewardSet s = paper_reward_set();
  s.feet_edge_rule = FeetEdgeRule::HurdleGap;
  s.params.tracking_sigma = 0.3;
  auto back = io::read_reward_set(io::reward_set_json(s));
  REQUIRE(back.ok());
  CHECK(back.value().weights == s.weights);
  CHECK(back.value().feet_edge_rule == FeetEdgeRule::HurdleGap);
  CHECK(back.value().params.tracking_sigma == 0.3);
  const std::string path = std::string(CMOE_TEST_TMP_DIR) + "/rewards.json";
  std::ofstream(path) << R"({"weights": {"tracking_lin_vel": 1.5, "torques": -1e-4}, "params": {"dt": 0.01}})";
  auto f = io::load_reward_set(path);
  REQUIRE(f.ok());
  CHECK(f.value().weight(RewardTerm::TrackingLinVel) == 1.5);
  CHECK(f.value().weight(RewardTerm::BaseHeight) == 0.0);  // absent: off
  CHECK(f.value().params.dt == 0.01);
}

TEST_CASE("bad reward files name what is wrong") {
  auto expect = [](const char* text, const char* needle) {
    INFO(text);
    auto r = io::read_reward_set(io::Json::parse(text));
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().message().find(needle) != std::string::npos);
  };
  expect(R"({"weights": {"feet_airtime": 1.0}})", "feet_airtime");
  expect(R"({"weights": {"torques": "a lot"}})", "/weights/torques");
  expect(R"({"weights": {}, "params": {"dt": 0}})", "/params/dt");
  expect(R"({"weights": {}, "feet_edge_rule": "sometimes"})", "feet_edge_rule");
  expect(R"({"weights": {}, "colour": 1})", "colour");
  expect(R"({"params": {}})", "/weights");
  auto missing = io::load_reward_set("/nonexistent/rewards.json");
  CHECK_FALSE(missing.ok());
}
