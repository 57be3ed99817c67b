// SPDX-License-Identifier: BSD-3-Clause
#pragma once

// The LibTorch peer of the policy benchmarks: the same actor-critic's inference path (state
// estimator, terrain estimator, gate, experts) as torch::nn modules holding copies of the same
// weights, run the way deploy code runs a policy (one thread, InferenceMode). Built only when
// CMake finds Torch (bench/CMakeLists.txt); `torch_peer_available()` is false otherwise.

#include <cmoe/policy/actor_critic.hpp>

#include <memory>
#include <string>

namespace cmoe::bench {

class TorchPeer {
 public:
  virtual ~TorchPeer() = default;
  /// actions (12 x batch, column-major) for observations (527 x batch, column-major: each
  /// sample's values contiguous, which is torch's row-major [batch, 527]).
  virtual void act(const float* obs, long batch, float* actions) = 0;
  /// "libtorch 1.13.1, 1 thread, InferenceMode"
  virtual std::string description() const = 0;
};

/// The peer for a CMoE or Vanilla MoE actor-critic (nullptr when Torch was not built in or the
/// variant has no gate).
std::unique_ptr<TorchPeer> make_torch_peer(const ActorCritic<float>& m);
bool torch_peer_available();

}  // namespace cmoe::bench
