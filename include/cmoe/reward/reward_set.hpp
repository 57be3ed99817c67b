// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// A weighted set of reward terms: total = sum_i w_i dt term_i (the authors multiply every
/// scale by dt at setup), with the per-term breakdown. `paper_reward_set()` holds the paper's
/// table weights. The feet-edge term is terrain-conditional (`FeetEdgeRule`):
///
///   Authors     on when terrain_level > 3 and the terrain is not stairs or discrete (their
///               code switches it off for env classes 2, 3, 4)
///   HurdleGap   only on hurdle and gap terrains (what the paper says)
///   Always      everywhere
///
/// The only_positive_rewards clip of legged_gym is an option, off as in the CMoE config.

#include "cmoe/core/status.hpp"
#include "cmoe/reward/terms.hpp"
#include "cmoe/terrain/generators.hpp"

#include <array>   // array
#include <cmath>   // isfinite
#include <string>  // string

namespace cmoe {

enum class FeetEdgeRule { Authors, HurdleGap, Always };

struct RewardSet {
  std::array<double, kRewardTermCount> weights{};  ///< per term, before the dt scaling; 0 = off
  RewardParams params;
  FeetEdgeRule feet_edge_rule = FeetEdgeRule::Authors;
  Index feet_edge_min_level = 4;  ///< Authors: level > 3
  bool only_positive = false;

  double& weight(RewardTerm t) noexcept { return weights[static_cast<std::size_t>(t)]; }
  double weight(RewardTerm t) const noexcept { return weights[static_cast<std::size_t>(t)]; }
};

/// The paper's reward table (its weights; dt = 0.02).
inline RewardSet paper_reward_set() {
  RewardSet s;
  const double w[kRewardTermCount] = {2.0, 2.0, -1.0, -0.05, -2.0, -15.0, -1.0, -15.0, 0.8, 1.0,
                                      -0.02, -0.5, -2.5e-7, -5e-4, -1e-5, -0.3, -2.0, -1.0, -1.0, -1.0};
  for (int i = 0; i < kRewardTermCount; ++i) s.weights[static_cast<std::size_t>(i)] = w[i];
  return s;
}

inline Status validate(const RewardSet& s) {
  for (int i = 0; i < kRewardTermCount; ++i)
    if (!std::isfinite(s.weights[static_cast<std::size_t>(i)]))
      return make_error(ErrorCode::NonFinite, std::string("weights/") + to_string(static_cast<RewardTerm>(i)),
                        "a finite weight", "NaN or Inf");
  const RewardParams& p = s.params;
  if (!(p.dt > 0 && std::isfinite(p.dt))) return make_error(ErrorCode::OutOfRange, "dt", "> 0", std::to_string(p.dt));
  if (!(p.tracking_sigma > 0)) return make_error(ErrorCode::OutOfRange, "tracking_sigma", "> 0", std::to_string(p.tracking_sigma));
  if (!(p.max_feet_distance >= p.min_feet_distance))
    return make_error(ErrorCode::OutOfRange, "max_feet_distance", ">= min_feet_distance", std::to_string(p.max_feet_distance));
  return {};
}

/// Whether the feet-edge term applies to the state's terrain.
inline bool feet_edge_enabled(const RewardSet& s, const RobotState& st) noexcept {
  const auto t = static_cast<TerrainType>(st.terrain_type);
  switch (s.feet_edge_rule) {
    case FeetEdgeRule::Always: return true;
    case FeetEdgeRule::HurdleGap: return t == TerrainType::Hurdle || t == TerrainType::Gap;
    case FeetEdgeRule::Authors:
      return st.terrain_level >= s.feet_edge_min_level && t != TerrainType::StairsUp &&
             t != TerrainType::StairsDown && t != TerrainType::Discrete;
  }
  return false;
}

/// The weighted total and each term's weighted contribution (w dt term; 0 for terms off).
struct RewardBreakdown {
  double total = 0;
  std::array<double, kRewardTermCount> terms{};
  double term(RewardTerm t) const noexcept { return terms[static_cast<std::size_t>(t)]; }
};

/// `joints`, when given, must come from reward_joint_sets(r) (terms.hpp).
inline RewardBreakdown compute_reward(const RewardSet& s, const RobotState& st, const RobotDescription& r,
                                      const RewardJointSets* joints = nullptr) {
  RewardBreakdown b;
  for (int i = 0; i < kRewardTermCount; ++i) {
    const auto t = static_cast<RewardTerm>(i);
    const double w = s.weight(t);
    if (w == 0.0) continue;
    if (t == RewardTerm::FeetEdge && !feet_edge_enabled(s, st)) continue;
    const double v = w * s.params.dt * reward_term(t, st, r, s.params, joints);
    b.terms[static_cast<std::size_t>(i)] = v;
    b.total += v;
  }
  if (s.only_positive && b.total < 0) b.total = 0;
  return b;
}

}  // namespace cmoe
