// SPDX-License-Identifier: BSD-3-Clause
// The LibTorch peer (see torch_peer.hpp): torch::nn::Sequential stacks of Linear and ELU with
// the actor-critic's weights, the CMoE inference graph in torch ops.
#include "common/torch_peer.hpp"

#include <torch/torch.h>

#include <cstring>
#include <dlfcn.h>
#include <utility>
#include <vector>

namespace cmoe::bench {
namespace {

torch::Tensor to_tensor(const Matrix<float>& m) {  // (rows x cols) row-major, as torch stores W
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> r = m;
  return torch::from_blob(const_cast<float*>(r.data()), {r.rows(), r.cols()}).clone();
}
torch::Tensor to_tensor(const Vector<float>& v) {
  return torch::from_blob(const_cast<float*>(v.data()), {v.size()}).clone();
}

torch::nn::Linear linear(const Linear<float>& l) {
  torch::nn::Linear t(torch::nn::LinearOptions(l.n_in(), l.n_out()));
  torch::NoGradGuard g;
  t->weight.copy_(to_tensor(l.W));
  t->bias.copy_(to_tensor(l.b));
  return t;
}

void append_activation(torch::nn::Sequential& s, Activation a) {
  switch (a) {
    case Activation::Identity: return;
    case Activation::ReLU: s->push_back(torch::nn::ReLU()); return;
    case Activation::ELU: s->push_back(torch::nn::ELU()); return;
    case Activation::Tanh: s->push_back(torch::nn::Tanh()); return;
  }
}

torch::nn::Sequential sequential(const Mlp<float>& m) {
  torch::nn::Sequential s;
  for (Index k = 0; k < m.n_layers(); ++k) {
    s->push_back(linear(m.layers[static_cast<std::size_t>(k)]));
    append_activation(s, m.activation(k));
  }
  return s;
}

class LibTorchPeer final : public TorchPeer {
 public:
  explicit LibTorchPeer(const ActorCritic<float>& m)
      : se_(sequential(m.state_estimator.encoder)),
        se_mu_(linear(m.state_estimator.fc_mu)),
        se_v_(linear(m.state_estimator.fc_explicit)),
        te_(sequential(m.terrain_estimator.encoder)),
        te_mu_(linear(m.terrain_estimator.fc_mu)),
        gate_(sequential(m.gate.net)),
        n_frame_(layout_of(m.config).frame_size),
        n_history_(layout_of(m.config).history_size),
        n_heights_(layout_of(m.config).n_heights),
        n_obs_(layout_of(m.config).actor_size),
        n_act_(m.config.observation.n_actions) {
    for (const auto& e : m.actors.experts) experts_.push_back(sequential(e));
    torch::set_num_threads(1);
    torch::set_num_interop_threads(1);
    // Debian's LibTorch calls the system BLAS without telling it the thread count; an OpenBLAS
    // there is held to one thread as well
    if (void* f = dlsym(RTLD_DEFAULT, "openblas_set_num_threads")) reinterpret_cast<void (*)(int)>(f)(1);
    blas_ = "system BLAS";
    if (void* f = dlsym(RTLD_DEFAULT, "openblas_get_config")) blas_ = reinterpret_cast<const char* (*)()>(f)();
  }

  void act(const float* obs, long batch, float* actions) override {
    c10::InferenceMode guard;
    const torch::Tensor x = torch::from_blob(const_cast<float*>(obs), {batch, n_obs_});
    const torch::Tensor hist = x.narrow(1, 0, n_history_);
    const torch::Tensor heights = x.narrow(1, n_history_, n_heights_);
    const torch::Tensor h = se_->forward(hist);
    const torch::Tensor z = te_mu_->forward(te_->forward(heights));
    const torch::Tensor in =
        torch::cat({hist.narrow(1, 0, n_frame_), se_v_->forward(h), se_mu_->forward(h), heights, z}, 1);
    const torch::Tensor g = torch::softmax(gate_->forward(in), 1);
    torch::Tensor out = torch::zeros({batch, n_act_});
    for (std::size_t i = 0; i < experts_.size(); ++i)
      out += g.narrow(1, static_cast<long>(i), 1) * experts_[i]->forward(in);
    std::memcpy(actions, out.contiguous().data_ptr<float>(), sizeof(float) * static_cast<std::size_t>(batch * n_act_));
  }

  std::string description() const override {
    return std::string("libtorch ") + TORCH_VERSION + ", 1 thread, InferenceMode, nn::Sequential; BLAS: " + blas_;
  }

 private:
  torch::nn::Sequential se_;
  torch::nn::Linear se_mu_, se_v_;
  torch::nn::Sequential te_;
  torch::nn::Linear te_mu_;
  torch::nn::Sequential gate_;
  std::vector<torch::nn::Sequential> experts_;
  long n_frame_, n_history_, n_heights_, n_obs_, n_act_;
  std::string blas_;
};

}  // namespace

std::unique_ptr<TorchPeer> make_torch_peer(const ActorCritic<float>& m) {
  if (m.config.variant != PolicyVariant::CMoE) return nullptr;
  return std::make_unique<LibTorchPeer>(m);
}
bool torch_peer_available() { return true; }

}  // namespace cmoe::bench
