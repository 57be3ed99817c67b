// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Sinkhorn-Knopp balanced assignment, as the authors' `sinkhorn` (itself SwAV's) computes it:
///
///     Q = exp(S / eps)             S: scores (K prototypes x B samples), eps = 0.05
///     Q = Q / sum(Q)
///     repeat 3 times:
///       Q_kb = Q_kb / (K sum_b' Q_kb')       rows (prototypes) sum to 1/K
///       Q_kb = Q_kb / (B sum_k' Q_k'b)       columns (samples) sum to 1/B
///     q = B Q                              each sample's column sums to 1
///
/// Numerics. exp(S / eps) is computed as exp((S_kb - m_k) / eps) with m_k = max_b S_kb, the
/// largest score of prototype k. A per-prototype factor exp(-m_k / eps) multiplies row k of Q,
/// and the first row normalisation divides row k by its own sum, so the factor cancels exactly:
/// the result is the same function of S, but no entry exceeds 1 and every row holds a 1, so
/// nothing overflows for any finite scores and any batch (a per-sample shift would not cancel:
/// the columns are normalised only after the rows). For the same reason the global division by
/// sum(Q) is skipped (a common factor, cancelled by the first row step). If a column still sums
/// Very small entries still matter: a sample whose scores are all low gets its column scaled up
/// by the column normalisation. So when some score lies more than 60 eps (float; 600 eps in
/// double) below its prototype's maximum, where the linear path's entries would underflow after
/// the normalisations, the same iteration runs in the log domain instead, exact for any finite
/// scores. Cosine scores (range 2, i.e. 40 eps) always take the fast linear path. Sums are
/// accumulated in double.
///
/// Modes: a fixed number of iterations (the authors' 3), or, with `tolerance > 0`, iterate until
/// every prototype's total is within `tolerance` (relative) of B/K, up to `iterations`; the
/// report says whether that happened. Non-finite scores give a uniform q (1/K) and an error in
/// the report, never a NaN.

#include "cmoe/core/config.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"

#include <algorithm>  // max
#include <cmath>      // exp, log, abs, isfinite
#include <limits>     // numeric_limits

namespace cmoe {

struct SinkhornOptions {
  double epsilon = 0.05;  ///< scores are divided by epsilon before the exponential
  int iterations = 3;     ///< fixed iterations; with tolerance > 0, the most allowed
  double tolerance = 0;   ///< > 0: stop once the prototype totals are within this of B/K
};

inline Status validate(const SinkhornOptions& o) {
  if (!(o.epsilon > 0.0) || !std::isfinite(o.epsilon))
    return make_error(ErrorCode::OutOfRange, "epsilon", "> 0", std::to_string(o.epsilon));
  if (o.iterations < 1)
    return make_error(ErrorCode::OutOfRange, "iterations", ">= 1", std::to_string(o.iterations));
  if (!(o.tolerance >= 0.0))
    return make_error(ErrorCode::OutOfRange, "tolerance", ">= 0", std::to_string(o.tolerance));
  return {};
}

/// What a Sinkhorn run did.
struct SinkhornReport {
  int iterations = 0;        ///< iterations run
  bool converged = false;    ///< tolerance mode: the row marginals reached the tolerance
  double row_error = 0;      ///< max_k |K/B sum_b q_kb - 1| (prototype totals vs B/K)
  double column_error = 0;   ///< max_b |sum_k q_kb - 1|
  bool log_domain = false;   ///< the log-domain path was needed (underflowing columns)
  bool finite_input = true;  ///< false: the scores held NaN or Inf, q was set to 1/K
};

/// Scratch of a Sinkhorn run for up to `max_batch` samples.
template <class S>
struct SinkhornWorkspace {
  Vector<S> shift;         ///< m_k (K)
  Vector<S> row_scale;     ///< 1 / (K row sum) (K)
  Vector<double> row_sum;  ///< (K)
  Vector<double> col_sum;  ///< (max_batch)
  Matrix<double> log_q;    ///< log-domain fallback (K x max_batch)
};

template <class S>
SinkhornWorkspace<S> make_sinkhorn_workspace(Index n_prototypes, Index max_batch) {
  SinkhornWorkspace<S> ws;
  ws.shift = Vector<S>::Zero(n_prototypes);
  ws.row_scale = Vector<S>::Zero(n_prototypes);
  ws.row_sum = Vector<double>::Zero(n_prototypes);
  ws.col_sum = Vector<double>::Zero(max_batch);
  ws.log_q = Matrix<double>::Zero(n_prototypes, max_batch);
  return ws;
}

namespace detail {

// The same fixed-point iteration in the log domain, exact for any finite scores. Each step
// subtracts the log-sum-exp and the log of K or B separately, so that huge scores do not
// absorb the small offsets. Returns the iterations run; fills the report's convergence fields.
template <class S>
int sinkhorn_log_domain(const ConstMatrixRef<S>& scores, MatrixRef<S> q, const SinkhornOptions& o,
                        SinkhornWorkspace<S>& ws, SinkhornReport& rep) noexcept {
  const Index K = scores.rows(), B = scores.cols();
  auto L = ws.log_q.leftCols(B);
  L = scores.template cast<double>() / o.epsilon;
  const double log_k = std::log(static_cast<double>(K)), log_b = std::log(static_cast<double>(B));
  const int max_it = std::max(1, o.iterations);
  int it = 0;
  while (it < max_it) {
    ++it;
    for (Index k = 0; k < K; ++k) {
      const double m = L.row(k).maxCoeff();
      L.row(k).array() -= m;
      L.row(k).array() -= std::log(L.row(k).array().exp().sum());
      L.row(k).array() -= log_k;
    }
    for (Index b = 0; b < B; ++b) {
      const double m = L.col(b).maxCoeff();
      L.col(b).array() -= m;
      L.col(b).array() -= std::log(L.col(b).array().exp().sum());
      L.col(b).array() -= log_b;
    }
    if (o.tolerance > 0) {
      double err = 0;
      for (Index k = 0; k < K; ++k)
        err = std::max(err, std::abs(std::exp(L.row(k).maxCoeff() + log_k) *
                                         (L.row(k).array() - L.row(k).maxCoeff()).exp().sum() -
                                     1.0));
      rep.row_error = err;
      if (err <= o.tolerance) {
        rep.converged = true;
        break;
      }
    }
  }
  L.array() += log_b;
  q = L.array().exp().matrix().template cast<S>();
  return it;
}

// Below this exponent (of the shifted scores over eps) the linear path would lose entries to
// underflow after its normalisations; the log-domain path is used instead.
template <class S>
constexpr double linear_path_floor() noexcept {
  return sizeof(S) >= 8 ? -600.0 : -60.0;
}

}  // namespace detail

/// Balanced soft assignment of B samples to K prototypes: q (K x B, columns sum to 1) from
/// scores (K x B). `q` must not alias `scores`. Allocation-free once `ws` is made for K and at
/// least B columns.
template <class S>
SinkhornReport sinkhorn(const ConstMatrixRef<S>& scores, MatrixRef<S> q, SinkhornWorkspace<S>& ws,
                        const SinkhornOptions& o = {}) noexcept {
  const Index K = scores.rows(), B = scores.cols();
  CMOE_ASSERT(q.rows() == K && q.cols() == B, "sinkhorn: q shape");
  CMOE_ASSERT(ws.row_sum.size() == K && ws.col_sum.size() >= B, "sinkhorn: workspace size");
  SinkhornReport rep;
  if (K == 0 || B == 0) return rep;
  if (!scores.allFinite()) {
    q.setConstant(S(1) / static_cast<S>(K));
    rep.finite_input = false;
    return rep;
  }
  const S inv_eps = static_cast<S>(1.0 / o.epsilon);
  const double dK = static_cast<double>(K), dB = static_cast<double>(B);
  auto r = ws.row_sum.head(K);
  auto c = ws.col_sum.head(B);
  const int max_it = std::max(1, o.iterations);

  // the largest and smallest score of each prototype; the dynamic range decides the path
  double min_arg = 0;
  for (Index k = 0; k < K; ++k) {
    ws.shift(k) = scores.row(k).maxCoeff();
    const double lo = static_cast<double>(scores.row(k).minCoeff());
    min_arg = std::min(min_arg, (lo - static_cast<double>(ws.shift(k))) / o.epsilon);
  }
  bool log_path = min_arg < detail::linear_path_floor<S>();
  int it = 0;
  if (!log_path) {
    // exp((S - m_k) / eps), with the row sums accumulated on the way
    r.setZero();
    for (Index b = 0; b < B; ++b) {
      q.col(b) = ((scores.col(b) - ws.shift).array() * inv_eps).exp().matrix();
      r += q.col(b).template cast<double>();
    }
    while (it < max_it) {
      ++it;
      // rows: divide by K x row sum, accumulating the column sums
      ws.row_scale = (1.0 / (dK * r.array())).matrix().template cast<S>();
      for (Index b = 0; b < B; ++b) {
        q.col(b).array() *= ws.row_scale.array();
        c(b) = q.col(b).template cast<double>().sum();
      }
      if (!(c.minCoeff() > 0.0) || !c.allFinite()) {
        log_path = true;  // defensive: the range check should have caught this
        break;
      }
      // columns: divide by B x column sum, accumulating the row sums (targets: 1/K)
      r.setZero();
      for (Index b = 0; b < B; ++b) {
        q.col(b) *= static_cast<S>(1.0 / (dB * c(b)));
        r += q.col(b).template cast<double>();
      }
      rep.row_error = (r.array() * dK - 1.0).abs().maxCoeff();
      if (o.tolerance > 0 && rep.row_error <= o.tolerance) {
        rep.converged = true;
        break;
      }
    }
    if (!log_path) q *= static_cast<S>(dB);  // q = B Q
  }
  if (log_path) {
    rep.log_domain = true;
    rep.converged = false;
    it = detail::sinkhorn_log_domain(scores, q, o, ws, rep);
    r.setZero();
    for (Index b = 0; b < B; ++b) r += q.col(b).template cast<double>();
    rep.row_error = (r.array() * (dK / dB) - 1.0).abs().maxCoeff();
  }
  rep.iterations = it;
  double col_err = 0;
  for (Index b = 0; b < B; ++b)
    col_err = std::max(col_err, std::abs(q.col(b).template cast<double>().sum() - 1.0));
  rep.column_error = col_err;
  return rep;
}

}  // namespace cmoe
