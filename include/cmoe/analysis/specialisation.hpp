// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// How specialised a mixture's experts are: gate activations recorded per policy step with a
/// label (the terrain, or the segment of a mixed course), and the numbers the paper's claims
/// rest on: CMoE's gates cluster by terrain where a vanilla mixture's stay near uniform.
///
///   per label      mean activation (the label's mean gate vector), its entropy, the mean of
///                  the samples' entropies (nats; divided by ln N in the normalised ones, so
///                  1 is uniform and 0 one expert), the dominant expert
///   silhouette     of the gate vectors with the labels as clusters, Euclidean (scikit-learn's
///                  silhouette_score): near 1 when each terrain's gates sit apart from the
///                  others', near 0 when they overlap
///   NMI            normalised mutual information between the label and the sample's dominant
///                  expert (arg max of the gate), arithmetic normalisation (scikit-learn's
///                  normalized_mutual_info_score): 1 when the expert tells the terrain, 0 when
///                  it tells nothing
///   Jensen-Shannon the divergence between two labels' mean activations, base 2 (in [0, 1];
///                  SciPy's jensenshannon is its square root), per pair and averaged
///
/// The silhouette costs O(S^2) distances: above `max_silhouette_samples` it is taken over an
/// even-strided subsample of each label (the same samples every time).

#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"

CMOE_EIGEN_INCLUDE_BEGIN  // GCC bug 105593, see core/types.hpp
#include <Eigen/Core>
CMOE_EIGEN_INCLUDE_END

#include <algorithm>  // max, min, max_element
#include <cmath>      // log, sqrt, isfinite
#include <limits>     // numeric_limits
#include <string>     // string, to_string
#include <vector>     // vector

namespace cmoe {

/// Gate activations, one sample per robot and policy step, column by column.
struct GateLog {
  Index n_experts = 0;
  std::vector<std::string> label_names;  ///< label k's name (a terrain, a course segment)
  std::vector<int> label;                ///< per sample: an index into label_names
  std::vector<Index> robot;              ///< per sample: the robot (benchmark index)
  std::vector<double> time, x, y;        ///< per sample: episode time (s), base position (m)
  std::vector<float> weights;            ///< per sample n_experts values, sample after sample

  Index size() const noexcept { return static_cast<Index>(label.size()); }
  /// Appends one sample (w: n_experts values).
  void add(int lab, Index rob, double t, double px, double py, const float* w) {
    label.push_back(lab);
    robot.push_back(rob);
    time.push_back(t);
    x.push_back(px);
    y.push_back(py);
    weights.insert(weights.end(), w, w + n_experts);
  }
  /// The activations as an n_experts x size() matrix (a view).
  Eigen::Map<const Matrix<float>> matrix() const noexcept {
    return Eigen::Map<const Matrix<float>>(weights.data(), n_experts, size());
  }
};

/// Whether a log is consistent: equal lengths, labels in range, finite weights >= 0.
inline Status validate(const GateLog& g) {
  const std::size_t n = g.label.size();
  if (g.n_experts < 1) return make_error(ErrorCode::OutOfRange, "n_experts", ">= 1", std::to_string(g.n_experts), "GateLog");
  if (g.robot.size() != n || g.time.size() != n || g.x.size() != n || g.y.size() != n)
    return make_error(ErrorCode::SizeMismatch, "robot/time/x/y", std::to_string(n) + " samples", "other lengths", "GateLog");
  if (g.weights.size() != n * static_cast<std::size_t>(g.n_experts))
    return make_error(ErrorCode::SizeMismatch, "weights", std::to_string(n) + " x " + std::to_string(g.n_experts),
                      std::to_string(g.weights.size()), "GateLog");
  for (std::size_t i = 0; i < n; ++i)
    if (g.label[i] < 0 || static_cast<std::size_t>(g.label[i]) >= g.label_names.size())
      return make_error(ErrorCode::OutOfRange, "label[" + std::to_string(i) + "]",
                        "in [0, " + std::to_string(g.label_names.size()) + ")", std::to_string(g.label[i]), "GateLog");
  for (std::size_t i = 0; i < g.weights.size(); ++i)
    if (!(std::isfinite(g.weights[i]) && g.weights[i] >= 0))
      return make_error(ErrorCode::NonFinite, "weights[" + std::to_string(i) + "]", "finite and >= 0",
                        std::to_string(g.weights[i]), "GateLog");
  return {};
}

/// Entropy (nats) of a distribution given by non-negative weights (normalised here; 0 for none).
template <class V>
double entropy(const V& p) {
  double s = 0;
  for (Index i = 0; i < static_cast<Index>(p.size()); ++i) s += static_cast<double>(p[i]);
  if (!(s > 0)) return 0.0;
  double h = 0;
  for (Index i = 0; i < static_cast<Index>(p.size()); ++i) {
    const double q = static_cast<double>(p[i]) / s;
    if (q > 0) h -= q * std::log(q);
  }
  return h;
}

/// Jensen-Shannon divergence, base 2 (in [0, 1]), of two distributions of the same length
/// (each normalised here).
inline double jensen_shannon(const Vector<double>& p, const Vector<double>& q) {
  const double sp = p.sum(), sq = q.sum();
  if (!(sp > 0) || !(sq > 0) || p.size() != q.size()) return std::numeric_limits<double>::quiet_NaN();
  double d = 0;
  for (Index i = 0; i < p.size(); ++i) {
    const double a = p(i) / sp, b = q(i) / sq, m = 0.5 * (a + b);
    if (a > 0) d += 0.5 * a * std::log2(a / m);
    if (b > 0) d += 0.5 * b * std::log2(b / m);
  }
  return std::clamp(d, 0.0, 1.0);
}

/// Mean silhouette of points X (d x S) with cluster labels (scikit-learn's silhouette_score):
/// per sample (b - a) / max(a, b), a its mean distance to its own cluster's other points, b the
/// smallest mean distance to another cluster; 0 for a sample alone in its cluster. NaN unless
/// there are 2 <= clusters <= S - 1.
inline double silhouette_score(const Matrix<double>& X, const std::vector<int>& labels) {
  const Index S = X.cols();
  if (static_cast<Index>(labels.size()) != S || S < 2) return std::numeric_limits<double>::quiet_NaN();
  int L = 0;
  for (int l : labels) {
    if (l < 0) return std::numeric_limits<double>::quiet_NaN();
    L = std::max(L, l + 1);
  }
  std::vector<Index> count(static_cast<std::size_t>(L), 0);
  for (int l : labels) ++count[static_cast<std::size_t>(l)];
  Index used = 0;
  for (Index c : count) used += c > 0 ? 1 : 0;
  if (used < 2 || used > S - 1) return std::numeric_limits<double>::quiet_NaN();
  const Vector<double> sq = X.colwise().squaredNorm().transpose();
  std::vector<double> sum(static_cast<std::size_t>(L));
  double total = 0;
  for (Index i = 0; i < S; ++i) {
    std::fill(sum.begin(), sum.end(), 0.0);
    for (Index j = 0; j < S; ++j) {
      if (j == i) continue;
      const double d2 = sq(i) + sq(j) - 2.0 * X.col(i).dot(X.col(j));
      sum[static_cast<std::size_t>(labels[static_cast<std::size_t>(j)])] += std::sqrt(std::max(0.0, d2));
    }
    const std::size_t own = static_cast<std::size_t>(labels[static_cast<std::size_t>(i)]);
    if (count[own] < 2) continue;  // alone in its cluster: 0
    const double a = sum[own] / static_cast<double>(count[own] - 1);
    double b = std::numeric_limits<double>::infinity();
    for (std::size_t c = 0; c < sum.size(); ++c)
      if (c != own && count[c] > 0) b = std::min(b, sum[c] / static_cast<double>(count[c]));
    const double m = std::max(a, b);
    total += m > 0 ? (b - a) / m : 0.0;
  }
  return total / static_cast<double>(S);
}

/// Normalised mutual information between two labellings, arithmetic normalisation
/// (scikit-learn's normalized_mutual_info_score): MI / ((H(a) + H(b)) / 2); 1 when both put
/// everything in one class, 0 when the MI is 0. NaN for different lengths or negative labels.
inline double normalized_mutual_information(const std::vector<int>& a, const std::vector<int>& b) {
  const std::size_t n = a.size();
  if (b.size() != n || n == 0) return std::numeric_limits<double>::quiet_NaN();
  int La = 0, Lb = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (a[i] < 0 || b[i] < 0) return std::numeric_limits<double>::quiet_NaN();
    La = std::max(La, a[i] + 1);
    Lb = std::max(Lb, b[i] + 1);
  }
  Matrix<double> joint = Matrix<double>::Zero(La, Lb);
  for (std::size_t i = 0; i < n; ++i) joint(a[i], b[i]) += 1.0;
  joint /= static_cast<double>(n);
  const Vector<double> pa = joint.rowwise().sum(), pb = joint.colwise().sum().transpose();
  Index ca = 0, cb = 0;
  for (Index i = 0; i < La; ++i) ca += pa(i) > 0 ? 1 : 0;
  for (Index j = 0; j < Lb; ++j) cb += pb(j) > 0 ? 1 : 0;
  if (ca == 1 && cb == 1) return 1.0;
  double mi = 0;
  for (Index i = 0; i < La; ++i)
    for (Index j = 0; j < Lb; ++j)
      if (joint(i, j) > 0) mi += joint(i, j) * std::log(joint(i, j) / (pa(i) * pb(j)));
  if (!(mi > 0)) return 0.0;
  const double norm = std::max(0.5 * (entropy(pa) + entropy(pb)), std::numeric_limits<double>::epsilon());
  return std::min(1.0, mi / norm);
}

struct SpecialisationConfig {
  Index max_silhouette_samples = 4000;  ///< above this, an even-strided subsample per label
};

/// One label's activations.
struct LabelActivation {
  std::string name;
  Index samples = 0;
  Vector<double> mean;            ///< mean gate vector (n_experts)
  double mean_entropy = 0;        ///< of the samples' gates, / ln N (1: uniform, 0: one expert)
  double entropy_of_mean = 0;     ///< of the mean gate, / ln N
  Index dominant = -1;            ///< the expert with the largest mean weight
};

struct SpecialisationReport {
  Index n_experts = 0, samples = 0;
  std::vector<LabelActivation> labels;  ///< those with samples, in label order
  double silhouette = 0;                ///< gate vectors, labels as clusters
  Index silhouette_samples = 0;         ///< how many samples it was computed on
  double nmi = 0;                       ///< label against the dominant expert per sample
  Matrix<double> js;                    ///< pairwise Jensen-Shannon (base 2) of the labels' means
  double mean_js = 0;                   ///< over the pairs (0 with one label)
  double mean_entropy = 0;              ///< over all samples, / ln N
};

/// The specialisation metrics of a log (errors: an inconsistent log, no samples).
inline Result<SpecialisationReport> specialisation(const GateLog& g, const SpecialisationConfig& c = {}) {
  if (Status s = validate(g); !s) return s.error();
  if (g.size() == 0) return make_error(ErrorCode::InvalidArgument, "samples", ">= 1", "0", "GateLog");
  if (c.max_silhouette_samples < 2)
    return make_error(ErrorCode::OutOfRange, "max_silhouette_samples", ">= 2", std::to_string(c.max_silhouette_samples),
                      "SpecialisationConfig");
  const Index N = g.n_experts, S = g.size(), L = static_cast<Index>(g.label_names.size());
  const double lnN = N > 1 ? std::log(static_cast<double>(N)) : 1.0;
  const auto W = g.matrix();
  SpecialisationReport r;
  r.n_experts = N;
  r.samples = S;
  // per label
  Matrix<double> sum = Matrix<double>::Zero(N, L);
  Vector<double> ent = Vector<double>::Zero(L);
  std::vector<Index> count(static_cast<std::size_t>(L), 0);
  std::vector<int> dominant(static_cast<std::size_t>(S));
  double all_entropy = 0;
  for (Index s = 0; s < S; ++s) {
    const int l = g.label[static_cast<std::size_t>(s)];
    const Vector<double> w = W.col(s).cast<double>();
    sum.col(l) += w;
    const double h = entropy(w) / lnN;
    ent(l) += h;
    all_entropy += h;
    ++count[static_cast<std::size_t>(l)];
    Index k = 0;
    w.maxCoeff(&k);
    dominant[static_cast<std::size_t>(s)] = static_cast<int>(k);
  }
  r.mean_entropy = all_entropy / static_cast<double>(S);
  for (Index l = 0; l < L; ++l) {
    const Index n = count[static_cast<std::size_t>(l)];
    if (n == 0) continue;
    LabelActivation a;
    a.name = g.label_names[static_cast<std::size_t>(l)];
    a.samples = n;
    a.mean = sum.col(l) / static_cast<double>(n);
    a.mean_entropy = ent(l) / static_cast<double>(n);
    a.entropy_of_mean = entropy(a.mean) / lnN;
    a.mean.maxCoeff(&a.dominant);
    r.labels.push_back(std::move(a));
  }
  const Index P = static_cast<Index>(r.labels.size());
  r.js = Matrix<double>::Zero(P, P);
  double js_sum = 0;
  for (Index i = 0; i < P; ++i)
    for (Index j = i + 1; j < P; ++j) {
      const double d = jensen_shannon(r.labels[static_cast<std::size_t>(i)].mean, r.labels[static_cast<std::size_t>(j)].mean);
      r.js(i, j) = r.js(j, i) = d;
      js_sum += d;
    }
  r.mean_js = P > 1 ? js_sum / (0.5 * static_cast<double>(P * (P - 1))) : 0.0;
  r.nmi = normalized_mutual_information(g.label, dominant);
  // silhouette, on an even-strided subsample of each label when the log is large
  std::vector<Index> pick;
  if (S <= c.max_silhouette_samples) {
    for (Index s = 0; s < S; ++s) pick.push_back(s);
  } else {
    const double keep = static_cast<double>(c.max_silhouette_samples) / static_cast<double>(S);
    std::vector<Index> seen(static_cast<std::size_t>(L), 0), taken(static_cast<std::size_t>(L), 0);
    for (Index s = 0; s < S; ++s) {
      const std::size_t l = static_cast<std::size_t>(g.label[static_cast<std::size_t>(s)]);
      // take the sample when the label's quota, keep x seen, passes the next whole number
      ++seen[l];
      const Index want = static_cast<Index>(std::floor(keep * static_cast<double>(seen[l])));
      if (want > taken[l]) {
        pick.push_back(s);
        ++taken[l];
      }
    }
  }
  Matrix<double> X(N, static_cast<Index>(pick.size()));
  std::vector<int> lab(pick.size());
  for (std::size_t i = 0; i < pick.size(); ++i) {
    X.col(static_cast<Index>(i)) = W.col(pick[i]).cast<double>();
    lab[i] = g.label[static_cast<std::size_t>(pick[i])];
  }
  r.silhouette = silhouette_score(X, lab);
  r.silhouette_samples = static_cast<Index>(pick.size());
  return r;
}

}  // namespace cmoe
