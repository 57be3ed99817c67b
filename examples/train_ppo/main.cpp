// SPDX-License-Identifier: BSD-3-Clause
// Trains a policy with PPO on ContextReach and saves it as a cmoe model file. A template for
// training against any cmoe::VecEnv: replace the environment, keep the loop.
//
//     train_ppo [cmoe|vanilla_moe|base] [iterations] [output.cmoe]
#include <cmoe/io.hpp>
#include <cmoe/rl.hpp>

#include <cstdio>
#include <cstdlib>
#include <string>

int main(int argc, char** argv) {
  const std::string variant_name = argc > 1 ? argv[1] : "cmoe";
  const int iterations = argc > 2 ? std::atoi(argv[2]) : 100;
  const std::string out = argc > 3 ? argv[3] : "context_reach_" + variant_name + ".cmoe";
  cmoe::PolicyVariant variant{};
  if (!cmoe::policy_variant_from_string(variant_name, variant) || iterations < 1) {
    std::fprintf(stderr, "usage: train_ppo [cmoe|vanilla_moe|base] [iterations] [output.cmoe]\n");
    return 2;
  }

  cmoe::ContextReachConfig task;  // 64 environments, 4 contexts
  auto env = cmoe::make_context_reach<float>(task);
  if (!env.ok()) {
    std::fprintf(stderr, "%s\n", env.error().message().c_str());
    return 1;
  }
  cmoe::Rng rng(1);
  auto model = cmoe::make_actor_critic<float>(cmoe::context_reach_policy(variant, task), rng);
  auto runner = cmoe::make_on_policy_runner(model, env.value(), cmoe::official_ppo_config());
  if (!runner.ok()) {
    std::fprintf(stderr, "%s\n", runner.error().message().c_str());
    return 1;
  }
  std::printf("%s on ContextReach: %ld parameters\n", variant_name.c_str(),
              static_cast<long>(cmoe::parameter_count(model)));
  std::printf("%5s %8s %9s %9s %11s %8s %9s\n", "iter", "reward", "surrogate", "value",
              "contrastive", "kl", "lr");
  for (int i = 0; i < iterations; ++i) {
    const cmoe::IterationStats it = runner.value().iterate(rng);
    if (!it.update.status.ok())
      std::fprintf(stderr, "iteration %d: %s\n", i, it.update.status.error().message().c_str());
    if (i % 10 == 0 || i + 1 == iterations)
      std::printf("%5d %8.3f %9.4f %9.4f %11.4f %8.4f %9.2e\n", i, it.mean_reward,
                  it.update.surrogate_loss, it.update.value_loss, it.update.contrastive_loss,
                  it.update.kl_mean, it.update.learning_rate);
  }
  if (cmoe::Status s = cmoe::io::save_model(model, out); !s) {
    std::fprintf(stderr, "%s\n", s.error().message().c_str());
    return 1;
  }
  std::printf("saved %s\n", out.c_str());
  return 0;
}
