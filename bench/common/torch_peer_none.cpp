// SPDX-License-Identifier: BSD-3-Clause
// The LibTorch peer where Torch was not found (see torch_peer.hpp).
#include "common/torch_peer.hpp"

namespace cmoe::bench {

std::unique_ptr<TorchPeer> make_torch_peer(const ActorCritic<float>&) { return nullptr; }
bool torch_peer_available() { return false; }

}  // namespace cmoe::bench
