// SPDX-License-Identifier: BSD-3-Clause
#include "network_fixture.hpp"

#include "cmoe/io/policy_formats.hpp"

namespace cmoe::test {

ActorCritic<float> fixture_model(const Json& config) {
  auto c = io::read_actor_critic_config(config, "/config");
  REQUIRE_MESSAGE(c.ok(), c.error().message());
  ActorCritic<float> m(c.value());
  fill_hashed(m);
  return m;
}

ActorCritic<double> fixture_model_double(const Json& config) {
  auto c = io::read_actor_critic_config(config, "/config");
  REQUIRE_MESSAGE(c.ok(), c.error().message());
  ActorCritic<double> m(c.value());
  fill_hashed(m);
  return m;
}

ActorCritic<float> golden_model_file(const std::string& name) {
  auto m = io::load_model<ActorCritic<float>>(std::string(CMOE_GOLDEN_DIR) + "/" + name);
  REQUIRE_MESSAGE(m.ok(), m.error().message());
  return std::move(m).value();
}

}  // namespace cmoe::test
