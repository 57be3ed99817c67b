// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/deploy/controller.hpp"
#include "cmoe/io/deploy_formats.hpp"

#include <doctest/doctest.h>

#include <cstring>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

using namespace cmoe;
using cmoe::io::Json;

namespace {

std::string policy_file_path(const std::string& name) { return std::string(CMOE_TEST_TMP_DIR) + "/" + name; }

PolicyPackage small_package(std::uint64_t seed = 1) {
  ActorCriticConfig c = official_config(PolicyVariant::CMoE);
  c.actor_hidden = {24, 16};
  c.critic_hidden = {16};
  c.gate_hidden = {16};
  Rng rng(seed);
  PolicyPackage p;
  p.network = make_actor_critic<float>(c, rng);
  p.spec = paper_policy_spec();
  Vector<float> obs(p.network.layout().actor_size);
  fill_normal(rng, obs);
  p.test = make_test_vector(p.network, obs);
  return p;
}

// the JSON document of a package, to be edited by the cases below
Json policy_doc(const PolicyPackage& p) {
  auto bytes = io::encode_model(p, io::Encoding::Json);
  REQUIRE(bytes.ok());
  return Json::parse(bytes.value().begin(), bytes.value().end());
}

Result<PolicyPackage> load_doc(const Json& doc) {
  const std::string text = doc.dump();
  return io::load_policy_from_memory(text.data(), text.size(), "edited.json");
}

}  // namespace

TEST_CASE("a policy file round-trips: network bit for bit, spec, test vector, both encodings") {
  const PolicyPackage p = small_package();
  for (const char* name : {"policy.json", "policy.cmoe"}) {
    INFO(name);
    const std::string path = policy_file_path(name);
    REQUIRE(io::save_policy(p, path).ok());
    auto back = io::load_policy(path);
    REQUIRE(back.ok());
    const PolicyPackage& q = back.value();
    const auto a = tensors(p.network), b = tensors(q.network);
    REQUIRE(a.size() == b.size());
    for (std::size_t i = 0; i < a.size(); ++i) CHECK(std::memcmp(a[i].data, b[i].data, sizeof(float) * static_cast<std::size_t>(a[i].size())) == 0);
    CHECK(q.spec.robot.joint_names() == p.spec.robot.joint_names());
    for (std::size_t i = 0; i < 12; ++i) {
      CHECK(q.spec.robot.joints[i].kp == p.spec.robot.joints[i].kp);
      CHECK(q.spec.robot.joints[i].default_position == p.spec.robot.joints[i].default_position);
      CHECK(q.spec.robot.joints[i].lower == p.spec.robot.joints[i].lower);
    }
    CHECK(q.spec.robot.action_scale == 0.25);
    CHECK(q.spec.robot.policy_dt() == doctest::Approx(0.02));
    CHECK(q.spec.observation == p.spec.observation);
    CHECK(q.spec.map.dx == p.spec.map.dx);
    CHECK(q.spec.map.frame == p.spec.map.frame);
    CHECK(q.spec.map.readout == p.spec.map.readout);
    CHECK(q.test.observation == p.test.observation);
    CHECK(q.test.action == p.test.action);
    // and it drives a controller
    auto c = make_controller(q.spec, std::make_shared<const ActorCritic<float>>(q.network));
    CHECK(c.ok());
  }
}

TEST_CASE("a policy whose network does not reproduce its test vector is refused at load") {
  PolicyPackage p = small_package(2);
  p.test.action(3) += 0.01f;  // as if the weights had changed since
  const std::string path = policy_file_path("policy_bad_vector.json");
  REQUIRE(io::save_policy(p, path).ok());
  auto r = io::load_policy(path);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::TestVectorMismatch);
  CHECK(r.error().file == path);
  CHECK(r.error().path == "test_vector/action/3");
  // a damaged weight in the file
  PolicyPackage good = small_package(3);
  Json doc = policy_doc(good);
  REQUIRE(load_doc(doc).ok());
  Json& w = doc["tensors"].at("state_estimator.encoder.0.weight");  // (feeds v̂ and z_H to the actor)
  w["data"][0] = w["data"][0].get<double>() + 0.5;
  auto d = load_doc(doc);
  CHECK_FALSE(d.ok());
  if (!d.ok()) CHECK(d.error().code == ErrorCode::TestVectorMismatch);
  // no test vector: loads
  Json none = policy_doc(good);
  none["config"].erase("test_vector");
  CHECK(load_doc(none).ok());
}

TEST_CASE("policy files with a bad spec or test vector are refused with the path of what is wrong") {
  const PolicyPackage p = small_package(4);
  struct Case {
    const char* what;
    void (*edit)(Json&);
    ErrorCode code;
    const char* path;
  };
  const Case cases[] = {
      {"a spec observation unlike the network's", [](Json& d) { d["config"]["spec"]["observation"]["height_scale"] = 4.0; },
       ErrorCode::ShapeMismatch, "/config/spec/observation"},
      {"a default outside the joint's range", [](Json& d) { d["config"]["spec"]["robot"]["joints"][3]["default_position"] = 9.0; },
       ErrorCode::OutOfRange, "/config/spec/robot/joints/3/default_position"},
      {"a repeated joint name", [](Json& d) { d["config"]["spec"]["robot"]["joints"][1]["name"] = "left_hip_pitch_joint"; },
       ErrorCode::InvalidArgument, "/config/spec/robot/joints/1/name"},
      {"a negative kp", [](Json& d) { d["config"]["spec"]["robot"]["joints"][0]["kp"] = -1.0; }, ErrorCode::OutOfRange,
       "/config/spec/robot/joints/0"},
      {"an unknown spec field", [](Json& d) { d["config"]["spec"]["waist_scale"] = 0.35; }, ErrorCode::UnknownField, "/config/spec/waist_scale"},
      {"a missing joint field", [](Json& d) { d["config"]["spec"]["robot"]["joints"][2].erase("kd"); }, ErrorCode::MissingField,
       "/config/spec/robot/joints/2/kd"},
      {"a y-outer grid", [](Json& d) { d["config"]["spec"]["map"]["order"] = "y_outer"; }, ErrorCode::OutOfRange, "/config/spec/map/order"},
      {"an unknown height frame", [](Json& d) { d["config"]["spec"]["map"]["frame"] = "relative"; }, ErrorCode::OutOfRange,
       "/config/spec/map/frame"},
      {"a map grid unlike the observation's", [](Json& d) { d["config"]["spec"]["map"]["rows"] = 12; }, ErrorCode::ShapeMismatch,
       "/config/spec/map"},
      {"a string for the action scale", [](Json& d) { d["config"]["spec"]["robot"]["action_scale"] = "0.25"; }, ErrorCode::WrongType,
       "/config/spec/robot/action_scale"},
      {"a short test observation", [](Json& d) { d["config"]["test_vector"]["observation"].erase(0); }, ErrorCode::ShapeMismatch,
       "/config/test_vector/observation"},
      {"a non-number in the test action", [](Json& d) { d["config"]["test_vector"]["action"][5] = nullptr; }, ErrorCode::WrongType,
       "/config/test_vector/action/5"},
      {"a zero tolerance", [](Json& d) { d["config"]["test_vector"]["tolerance"] = 0.0; }, ErrorCode::OutOfRange,
       "/config/test_vector/tolerance"},
  };
  REQUIRE(load_doc(policy_doc(p)).ok());
  for (const Case& k : cases) {
    INFO(k.what);
    Json d = policy_doc(p);
    k.edit(d);
    auto r = load_doc(d);
    REQUIRE_FALSE(r.ok());
    INFO(r.error().message());
    CHECK(r.error().code == k.code);
    CHECK(r.error().path == k.path);
    CHECK(r.error().file == "edited.json");
  }
  // a truncated file
  auto bytes = io::encode_model(p, io::Encoding::MessagePack);
  REQUIRE(bytes.ok());
  auto t = io::load_policy_from_memory(bytes.value().data(), bytes.value().size() / 2, "half.cmoe");
  CHECK_FALSE(t.ok());
  // and a package whose parts do not fit is not written
  PolicyPackage mismatch = small_package(5);
  mismatch.spec.observation.dof_vel_scale = 0.1;
  CHECK_FALSE(io::save_policy(mismatch, policy_file_path("never.json")).ok());
}

TEST_CASE("a policy exported from a PyTorch checkpoint loads: the twin's test vector reproduces, the spec is the G1's") {
  // tests/golden/exported_small_policy.json: tools/export_checkpoint.py --policy on a small
  // 12-action CMoE checkpoint (tools/golden/make_network_golden.py); its test vector's action
  // is the PyTorch twin's
  const std::string path = std::string(CMOE_GOLDEN_DIR) + "/exported_small_policy.json";
  auto r = io::load_policy(path);
  INFO((r.ok() ? std::string("loaded") : r.error().message()));
  REQUIRE(r.ok());
  const PolicyPackage& p = r.value();
  CHECK(p.test.observation.size() == p.network.layout().actor_size);
  CHECK(p.test.action.cwiseAbs().maxCoeff() > 0.01f);  // a real action, not zeros
  const RobotDescription g1 = g1_description();
  REQUIRE(p.spec.robot.n_joints() == 12);
  for (std::size_t i = 0; i < 12; ++i) {
    const JointSpec &a = p.spec.robot.joints[i], &b = g1.joints[i];
    INFO(b.name);
    CHECK(a.name == b.name);
    CHECK(a.lower == b.lower);
    CHECK(a.upper == b.upper);
    CHECK(a.velocity_limit == b.velocity_limit);
    CHECK(a.effort_limit == b.effort_limit);
    CHECK(a.default_position == b.default_position);
    CHECK(a.kp == b.kp);
    CHECK(a.kd == b.kd);
  }
  CHECK(p.spec.robot.action_scale == g1.action_scale);
  CHECK(p.spec.robot.policy_dt() == g1.policy_dt());
  const ElevationMapConfig m;
  CHECK(p.spec.map.x_min == m.x_min);
  CHECK(p.spec.map.dx == m.dx);
  CHECK(p.spec.map.readout == m.readout);
  CHECK(p.spec.observation_clip == 100.0);
  // one changed test value and the same file is refused
  std::ifstream in(path);
  Json doc = Json::parse(in);
  doc["config"]["test_vector"]["action"][0] = doc["config"]["test_vector"]["action"][0].get<double>() + 1e-3;
  auto bad = load_doc(doc);
  CHECK_FALSE(bad.ok());
}

TEST_CASE("the tools read the network of an actor-critic file and of a policy file alike") {
  const PolicyPackage p = small_package(6);
  const std::string pf = policy_file_path("network_policy.cmoe"), af = policy_file_path("network_ac.cmoe");
  REQUIRE(io::save_policy(p, pf).ok());
  REQUIRE(io::save_model(p.network, af).ok());
  for (const std::string& f : {pf, af}) {
    INFO(f);
    auto n = io::load_network(f);
    REQUIRE(n.ok());
    const auto a = tensors(p.network);
    const auto b = tensors(static_cast<const ActorCritic<float>&>(n.value()));
    REQUIRE(a.size() == b.size());
    bool same = true;
    for (std::size_t i = 0; i < a.size(); ++i) same = same && a[i].flat() == b[i].flat();
    CHECK(same);
  }
  PolicyPackage bad = small_package(7);
  bad.test.action(0) += 0.5f;
  REQUIRE(io::save_policy(bad, pf).ok());
  auto r = io::load_network(pf);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::TestVectorMismatch);
  CHECK_FALSE(io::load_network(policy_file_path("no_such_file.cmoe")).ok());
}
