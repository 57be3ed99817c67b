// SPDX-License-Identifier: BSD-3-Clause
// Built with -fno-exceptions -fno-rtti: the library compiles and works without exceptions, and
// its error paths (a malformed model file) still report through Status/Result.
#include "cmoe/cmoe.hpp"

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#if defined(__cpp_exceptions) || defined(__EXCEPTIONS) || defined(__GXX_RTTI)
#error "this test must be compiled with -fno-exceptions -fno-rtti"
#endif

int main() {
  int failures = 0;
  auto check = [&failures](bool ok, const char* what) {
    if (!ok) {
      std::fprintf(stderr, "FAILED: %s\n", what);
      ++failures;
    }
  };
  cmoe::Rng rng(1);
  const auto m = cmoe::make_mlp<float>({8, 16, 4}, cmoe::Activation::ELU, rng);
  auto ws = cmoe::make_workspace(m, 1);
  cmoe::Vector<float> x = cmoe::Vector<float>::Ones(8);
  const cmoe::Vector<float> y = cmoe::forward(m, ws, x);
  check(y.allFinite(), "forward is finite");

  auto bytes = cmoe::io::encode_model(m, cmoe::io::Encoding::MessagePack);
  check(bytes.ok(), "encode");
  auto back = cmoe::io::load_model_from_memory<cmoe::Mlp<float>>(bytes.value().data(),
                                                                 bytes.value().size());
  check(back.ok(), "load");
  auto ws2 = cmoe::make_workspace(back.value(), 1);
  check(cmoe::Vector<float>(cmoe::forward(back.value(), ws2, x)) == y, "same outputs");

  const std::string bad = "{\"format\": \"cmoe.model\", \"version\": 1, \"kind\": \"mlp\", ";
  auto r = cmoe::io::load_model_from_memory<cmoe::Mlp<float>>(bad.data(), bad.size(), "bad");
  check(!r.ok() && r.error().code == cmoe::ErrorCode::Parse, "truncated file is a parse error");
  const std::string wrong = "{\"format\": \"cmoe.model\", \"version\": \"one\"}";
  auto w = cmoe::io::load_model_from_memory<cmoe::Mlp<float>>(wrong.data(), wrong.size(), "w");
  check(!w.ok() && w.error().code == cmoe::ErrorCode::Version, "version of the wrong type");
  // the deploy controller: built, stepped, and its refusal of a bad config reported as a Result
  {
    cmoe::Rng r2(2);
    cmoe::ActorCriticConfig ac = cmoe::official_config();
    ac.actor_hidden = {16};
    ac.critic_hidden = {16};
    auto model = std::make_shared<const cmoe::ActorCritic<float>>(cmoe::make_actor_critic<float>(ac, r2));
    auto made = cmoe::make_controller(cmoe::paper_policy_spec(), model);
    check(made.ok(), "controller built");
    if (made.ok()) {
      cmoe::PolicyController c = std::move(made).value();
      double q[12] = {}, qd[12] = {};
      float h[77] = {};
      cmoe::Measurement m;
      m.joint_positions = q;
      m.joint_velocities = qd;
      m.heights = h;
      check(c.step(m).mode == cmoe::ControllerMode::Running, "controller runs");
      q[1] = std::nan("");
      check(c.step(m).mode == cmoe::ControllerMode::Holding, "a NaN joint is held safe");
    }
    cmoe::ControllerConfig bad;
    bad.hold_ticks = -1;
    check(!cmoe::make_controller(cmoe::paper_policy_spec(), model, bad).ok(), "a bad controller config refused");
  }
  if (failures == 0) std::printf("no-exceptions build: ok\n");
  return failures == 0 ? 0 : 1;
}
