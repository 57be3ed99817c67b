// SPDX-License-Identifier: BSD-3-Clause
// Training checkpoints: a model file whose metadata restores the optimisers, the learning rate,
// the update count and the random streams exactly; a restored run continues as the original
// does; damaged checkpoints and checkpoints of another model are refused with the field named,
// and leave the optimiser as it was.

#include "cmoe/io/checkpoint_formats.hpp"
#include "cmoe/rl/context_reach.hpp"
#include "cmoe/rl/runner.hpp"

#include <doctest/doctest.h>

#include <fstream>
#include <string>
#include <vector>

using namespace cmoe;

namespace {
std::string tmp(const std::string& name) { return std::string(CMOE_TEST_TMP_DIR) + "/" + name; }

struct Run {
  ContextReachConfig task;
  std::unique_ptr<ContextReach<float>> env;
  ActorCritic<float> model;
  std::unique_ptr<OnPolicyRunner<float>> runner;
  Run(PolicyVariant v, std::uint64_t seed, const ActorCritic<float>* from = nullptr) {
    task.n_envs = 16;
    auto e = make_context_reach<float>(task);
    REQUIRE(e);
    env = std::make_unique<ContextReach<float>>(std::move(e).value());
    Rng init(seed);
    model = from ? *from : make_actor_critic<float>(context_reach_policy(v, task), init);
    PpoConfig pc;
    pc.n_steps = 8;
    pc.n_minibatches = 2;
    pc.n_epochs = 2;
    auto r = make_on_policy_runner(model, *env, pc);
    REQUIRE(r);
    runner = std::make_unique<OnPolicyRunner<float>>(std::move(r).value());
  }
};

bool same_adam(const Adam<float>& a, const Adam<float>& b) {
  if (a.names() != b.names() || a.step_count() != b.step_count()) return false;
  for (std::size_t i = 0; i < a.names().size(); ++i)
    if (a.exp_avg()[i] != b.exp_avg()[i] || a.exp_avg_sq()[i] != b.exp_avg_sq()[i]) return false;
  return true;
}
}  // namespace

TEST_CASE("checkpoint: the optimisers, learning rate, updates and random streams come back exactly") {
  for (PolicyVariant v : {PolicyVariant::CMoE, PolicyVariant::VanillaMoE, PolicyVariant::Base}) {
    CAPTURE(to_string(v));
    Run a(v, 3);
    Rng rng(11);
    for (int i = 0; i < 2; ++i) (void)a.runner->iterate(rng);
    io::TrainingState st;
    st.iteration = 2;
    st.rng = rng.state();
    st.levels = {0, 3, 9};
    Rng e0(1), e1(2), e2(3);
    (void)e1.normal();  // a cached Box-Muller spare
    st.env_rngs = {e0.state(), e1.state(), e2.state()};
    st.run = {{"variant", to_string(v)}};
    const std::string path = tmp(std::string("checkpoint_") + to_string(v) + ".cmoe");
    REQUIRE(io::save_checkpoint(path, a.model, a.runner->ppo(), st));
    // the checkpoint is a model file: the same parameters
    auto m = io::load_model<ActorCritic<float>>(path);
    REQUIRE(m);
    const auto pa = tensors(a.model), pb = tensors(m.value());
    REQUIRE(pa.size() == pb.size());
    for (std::size_t i = 0; i < pa.size(); ++i) CHECK(pa[i].matrix() == pb[i].matrix());
    // a fresh run on it, restored
    Run b(v, 99, &m.value());
    io::TrainingState back;
    const Status s = io::restore_checkpoint(path, b.runner->ppo(), back);
    REQUIRE_MESSAGE(s, s.message());
    CHECK(same_adam(a.runner->ppo().optimizer(), b.runner->ppo().optimizer()));
    CHECK(same_adam(a.runner->ppo().state_estimator_optimizer(), b.runner->ppo().state_estimator_optimizer()));
    CHECK(same_adam(a.runner->ppo().terrain_estimator_optimizer(), b.runner->ppo().terrain_estimator_optimizer()));
    CHECK(a.runner->ppo().optimizer().step_count() > 0);
    CHECK(b.runner->ppo().learning_rate() == a.runner->ppo().learning_rate());
    CHECK(b.runner->ppo().updates() == a.runner->ppo().updates());
    CHECK(back.iteration == 2);
    CHECK(back.levels == st.levels);
    CHECK(back.run == st.run);
    Rng r1(0), r2(0);
    r1.set_state(back.rng);
    r2.set_state(rng.state());
    CHECK(r1.next_u64() == r2.next_u64());
    REQUIRE(back.env_rngs.size() == 3);
    Rng q1(0);
    q1.set_state(back.env_rngs[1]);
    CHECK(q1.normal() == e1.normal());  // the spare too
  }
}

TEST_CASE("checkpoint: a restored update continues the original's exactly") {
  // both updates on the same rollout: the restored optimiser steps as the original one does
  Run a(PolicyVariant::CMoE, 4);
  Rng rng(5);
  for (int i = 0; i < 2; ++i) (void)a.runner->iterate(rng);
  io::TrainingState st;
  st.rng = rng.state();
  const std::string path = tmp("checkpoint_continue.cmoe");
  REQUIRE(io::save_checkpoint(path, a.model, a.runner->ppo(), st));
  auto m = io::load_model<ActorCritic<float>>(path);
  REQUIRE(m);
  Run b(PolicyVariant::CMoE, 4, &m.value());
  io::TrainingState back;
  REQUIRE(io::restore_checkpoint(path, b.runner->ppo(), back));
  Rng ra(8), rb(8);
  (void)a.runner->ppo().update(a.model, a.runner->storage(), ra);
  (void)b.runner->ppo().update(b.model, a.runner->storage(), rb);
  const auto pa = tensors(a.model), pb = tensors(b.model);
  for (std::size_t i = 0; i < pa.size(); ++i) CHECK(pa[i].matrix() == pb[i].matrix());
  CHECK(same_adam(a.runner->ppo().optimizer(), b.runner->ppo().optimizer()));
}

TEST_CASE("checkpoint: damaged checkpoints and another model's are refused, the optimiser untouched") {
  Run a(PolicyVariant::CMoE, 6);
  Rng rng(7);
  (void)a.runner->iterate(rng);
  io::TrainingState st;
  st.rng = rng.state();
  const std::string path = tmp("checkpoint_good.cmoe");
  REQUIRE(io::save_checkpoint(path, a.model, a.runner->ppo(), st));
  auto doc = io::read_document(path);
  REQUIRE(doc);
  auto refused = [&](io::Json d, const char* field) {
    const std::string p = tmp("checkpoint_bad.cmoe");
    const std::vector<std::uint8_t> bytes = io::Json::to_msgpack(d);
    std::ofstream(p, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    Run b(PolicyVariant::CMoE, 6, &a.model);
    const Adam<float> before = b.runner->ppo().optimizer();
    io::TrainingState s;
    const Status r = io::restore_checkpoint(p, b.runner->ppo(), s);
    REQUIRE_FALSE(r.ok());
    CHECK_MESSAGE(r.message().find(field) != std::string::npos, r.message());
    CHECK(same_adam(before, b.runner->ppo().optimizer()));
  };
  io::Json d = doc.value();
  d["metadata"]["checkpoint"]["version"] = 2;
  refused(d, "version");
  d = doc.value();
  d["metadata"]["checkpoint"]["rng"]["s"] = io::Json::array({0, 0, 0, 0});
  refused(d, "rng/s");
  d = doc.value();
  d["metadata"]["checkpoint"]["learning_rate"] = -1.0;
  refused(d, "learning_rate");
  d = doc.value();
  d["metadata"]["checkpoint"]["optimizers"]["main"]["exp_avg"].erase(d["metadata"]["checkpoint"]["optimizers"]["main"]["exp_avg"].begin());
  refused(d, "optimizers/main/exp_avg");
  d = doc.value();
  d["metadata"]["checkpoint"]["optimizers"].erase("main");
  refused(d, "optimizers/main");
  d = doc.value();
  d["metadata"]["checkpoint"]["env_rngs"] = io::Json::array({1});
  refused(d, "env_rngs");
  d = doc.value();
  d["metadata"].erase("checkpoint");
  refused(d, "checkpoint");
  // a checkpoint of a Vanilla MoE restored into a CMoE's optimiser: the tensors differ
  Run v(PolicyVariant::VanillaMoE, 6);
  (void)v.runner->iterate(rng);
  const std::string vpath = tmp("checkpoint_vanilla.cmoe");
  REQUIRE(io::save_checkpoint(vpath, v.model, v.runner->ppo(), st));
  Run b(PolicyVariant::CMoE, 6, &a.model);
  io::TrainingState s;
  CHECK_FALSE(io::restore_checkpoint(vpath, b.runner->ppo(), s).ok());
  // a truncated file
  {
    std::ifstream in(path, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(tmp("checkpoint_cut.cmoe"), std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  }
  CHECK_FALSE(io::restore_checkpoint(tmp("checkpoint_cut.cmoe"), b.runner->ppo(), s).ok());
  // a bad state is not written
  io::TrainingState bad = st;
  bad.levels = {1, 2};
  CHECK_FALSE(io::save_checkpoint(tmp("checkpoint_never.cmoe"), a.model, a.runner->ppo(), bad).ok());
}
