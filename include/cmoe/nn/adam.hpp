// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Adam with PyTorch's defaults and bias correction (torch.optim.Adam, single-tensor path,
/// amsgrad off). For step t with gradient g (plus weight_decay * p when that is non-zero):
///
///     m = beta1 m + (1 - beta1) g
///     v = beta2 v + (1 - beta2) g^2
///     p = p - (lr / (1 - beta1^t)) * m / (sqrt(v) / sqrt(1 - beta2^t) + eps)
///
/// The optimiser works on `TensorList` views, so it serves any model: build it from
/// `tensors(model)`, step it with `tensors(model)` and `tensors(grad)`. Its learning rate is a
/// public field so a schedule (PPO's KL-adaptive rule) can change it between steps.

#include "cmoe/core/config.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/nn/parameters.hpp"

#include <cmath>    // pow, sqrt
#include <cstdint>  // int64_t
#include <string>   // string
#include <vector>   // vector

namespace cmoe {

/// Adam hyper-parameters; the defaults are PyTorch's.
struct AdamOptions {
  double lr = 1e-3;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
  double weight_decay = 0.0;
};

/// Checks ranges: lr >= 0, betas in [0, 1), eps >= 0, weight_decay >= 0 (PyTorch's checks).
inline Status validate(const AdamOptions& o) {
  auto bad = [](const char* name, double v, const char* range) {
    return make_error(ErrorCode::OutOfRange, name, range, std::to_string(v), "AdamOptions");
  };
  if (!(o.lr >= 0.0)) return bad("lr", o.lr, ">= 0");
  if (!(o.beta1 >= 0.0 && o.beta1 < 1.0)) return bad("beta1", o.beta1, "in [0, 1)");
  if (!(o.beta2 >= 0.0 && o.beta2 < 1.0)) return bad("beta2", o.beta2, "in [0, 1)");
  if (!(o.eps >= 0.0)) return bad("eps", o.eps, ">= 0");
  if (!(o.weight_decay >= 0.0)) return bad("weight_decay", o.weight_decay, ">= 0");
  return {};
}

/// Adam optimiser state for one list of parameter tensors.
template <class S>
class Adam {
 public:
  AdamOptions options;  ///< hyper-parameters (lr may be changed between steps)

  Adam() = default;
  /// Zero moments shaped like `params` (see `validate(AdamOptions)` for the ranges).
  explicit Adam(const TensorList<S>& params, AdamOptions opts = {}) : options(opts) {
    CMOE_ASSERT(validate(opts).ok(), "Adam: options out of range");
    for (const auto& p : params) {
      names_.push_back(p.name);
      exp_avg_.push_back(Matrix<S>::Zero(p.rows, p.cols));
      exp_avg_sq_.push_back(Matrix<S>::Zero(p.rows, p.cols));
    }
  }

  /// Number of steps taken.
  std::int64_t step_count() const noexcept { return step_; }

  /// True when `params` and `grads` match the tensors this optimiser was built for.
  template <class T, class U>
  bool matches(const TensorList<T>& params, const TensorList<U>& grads) const noexcept {
    if (params.size() != exp_avg_.size() || !same_layout(params, grads)) return false;
    for (std::size_t i = 0; i < params.size(); ++i)
      if (params[i].name != names_[i] || params[i].rows != exp_avg_[i].rows() ||
          params[i].cols != exp_avg_[i].cols())
        return false;
    return true;
  }

  /// One update of every parameter from its gradient (see the file comment for the formula).
  void step(const TensorList<S>& params, const TensorList<S>& grads) noexcept {
    CMOE_ASSERT(matches(params, grads), "Adam step: params/grads do not match the optimiser");
    ++step_;
    // scalars in double, as PyTorch computes them in Python, then cast once
    const double bc1 = 1.0 - std::pow(options.beta1, static_cast<double>(step_));
    const double bc2 = 1.0 - std::pow(options.beta2, static_cast<double>(step_));
    const S step_size = static_cast<S>(options.lr / bc1);
    const S bc2_sqrt = static_cast<S>(std::sqrt(bc2));
    const S b1 = static_cast<S>(options.beta1), one_minus_b1 = static_cast<S>(1.0 - options.beta1);
    const S b2 = static_cast<S>(options.beta2), one_minus_b2 = static_cast<S>(1.0 - options.beta2);
    const S eps = static_cast<S>(options.eps);
    const S wd = static_cast<S>(options.weight_decay);
    for (std::size_t i = 0; i < params.size(); ++i) {
      auto p = params[i].flat().array();
      auto g = grads[i].flat().array();
      auto m = Eigen::Map<Vector<S>>(exp_avg_[i].data(), exp_avg_[i].size()).array();
      auto v = Eigen::Map<Vector<S>>(exp_avg_sq_[i].data(), exp_avg_sq_[i].size()).array();
      // operand order follows PyTorch's kernels (add_ with alpha, addcmul_, addcdiv_)
      if (options.weight_decay != 0.0) {
        const auto gd = g + wd * p;
        m = m * b1 + one_minus_b1 * gd;
        v = v * b2 + one_minus_b2 * gd * gd;
      } else {
        m = m * b1 + one_minus_b1 * g;
        v = v * b2 + one_minus_b2 * g * g;
      }
      p += (-step_size) * m / (v.sqrt() / bc2_sqrt + eps);
    }
  }

  /// The parameter tensors' names, in order (for checkpoints).
  const std::vector<std::string>& names() const noexcept { return names_; }
  /// First-moment estimates, one per parameter tensor (for checkpoints).
  std::vector<Matrix<S>>& exp_avg() noexcept { return exp_avg_; }
  const std::vector<Matrix<S>>& exp_avg() const noexcept { return exp_avg_; }
  /// Second-moment estimates, one per parameter tensor (for checkpoints).
  std::vector<Matrix<S>>& exp_avg_sq() noexcept { return exp_avg_sq_; }
  const std::vector<Matrix<S>>& exp_avg_sq() const noexcept { return exp_avg_sq_; }
  /// Sets the step counter (when restoring a checkpoint).
  void set_step_count(std::int64_t t) noexcept { step_ = t; }
  /// Clears the moments and the step counter.
  void reset() noexcept {
    for (auto& m : exp_avg_) m.setZero();
    for (auto& v : exp_avg_sq_) v.setZero();
    step_ = 0;
  }

 private:
  std::vector<std::string> names_;
  std::vector<Matrix<S>> exp_avg_;
  std::vector<Matrix<S>> exp_avg_sq_;
  std::int64_t step_ = 0;
};

}  // namespace cmoe
