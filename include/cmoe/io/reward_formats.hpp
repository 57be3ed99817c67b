// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// A reward set as a JSON file:
///
///   {"weights": {"tracking_lin_vel": 2.0, ...},          any subset of the 20 term names;
///                                                          absent terms are off (weight 0)
///    "params": {"dt": 0.02, "tracking_sigma": 0.25, ...},  optional, defaults otherwise
///    "feet_edge_rule": "authors" | "hurdle_gap" | "always",
///    "feet_edge_min_level": 4, "only_positive": false}
///
/// Unknown names and out-of-range values are errors naming the JSON path.

#include "cmoe/io/document.hpp"
#include "cmoe/io/fields.hpp"
#include "cmoe/reward/reward_set.hpp"

#include <string>  // string

namespace cmoe::io {

inline const char* to_string(FeetEdgeRule r) noexcept {
  switch (r) {
    case FeetEdgeRule::Authors: return "authors";
    case FeetEdgeRule::HurdleGap: return "hurdle_gap";
    case FeetEdgeRule::Always: return "always";
  }
  return "authors";
}

inline Json reward_set_json(const RewardSet& s) {
  Json w = Json::object();
  for (int i = 0; i < kRewardTermCount; ++i) {
    const auto t = static_cast<RewardTerm>(i);
    if (s.weight(t) != 0.0) w[cmoe::to_string(t)] = s.weight(t);
  }
  const RewardParams& p = s.params;
  return Json{{"weights", w},
              {"params", {{"dt", p.dt}, {"tracking_sigma", p.tracking_sigma}, {"air_time_target", p.air_time_target},
                          {"min_feet_distance", p.min_feet_distance}, {"max_feet_distance", p.max_feet_distance},
                          {"stumble_ratio", p.stumble_ratio}, {"collision_force", p.collision_force}}},
              {"feet_edge_rule", to_string(s.feet_edge_rule)},
              {"feet_edge_min_level", s.feet_edge_min_level},
              {"only_positive", s.only_positive}};
}

inline Result<RewardSet> read_reward_set(const Json& j, const std::string& path = {}) {
  if (Status st = expect_object(j, path); !st) return st.error();
  if (Status st = check_keys(j, path, {"weights", "params", "feet_edge_rule", "feet_edge_min_level", "only_positive"}); !st)
    return st.error();
  RewardSet s;
  auto wf = require_field(j, path, "weights");
  if (!wf.ok()) return wf.error();
  const std::string wpath = child_path(path, "weights");
  if (Status st = expect_object(*wf.value(), wpath); !st) return st.error();
  for (auto it = wf.value()->begin(); it != wf.value()->end(); ++it) {
    RewardTerm t{};
    if (!reward_term_from_string(it.key(), t))
      return make_error(ErrorCode::UnknownField, child_path(wpath, it.key()), "one of the 20 reward terms",
                        "\"" + it.key() + "\"");
    auto v = read_number(it.value(), child_path(wpath, it.key()), -1e6, 1e6);
    if (!v.ok()) return v.error();
    s.weight(t) = v.value();
  }
  if (const Json* pj = find_field(j, "params")) {
    const std::string pp = child_path(path, "params");
    if (Status st = expect_object(*pj, pp); !st) return st.error();
    if (Status st = check_keys(*pj, pp, {"dt", "tracking_sigma", "air_time_target", "min_feet_distance",
                                         "max_feet_distance", "stumble_ratio", "collision_force"});
        !st)
      return st.error();
    struct Field {
      const char* key;
      double* out;
      double lo;
    } fields[] = {{"dt", &s.params.dt, 1e-6},
                  {"tracking_sigma", &s.params.tracking_sigma, 1e-9},
                  {"air_time_target", &s.params.air_time_target, 0.0},
                  {"min_feet_distance", &s.params.min_feet_distance, 0.0},
                  {"max_feet_distance", &s.params.max_feet_distance, 0.0},
                  {"stumble_ratio", &s.params.stumble_ratio, 0.0},
                  {"collision_force", &s.params.collision_force, 0.0}};
    for (const Field& f : fields)
      if (const Json* v = find_field(*pj, f.key)) {
        auto r = read_number(*v, child_path(pp, f.key), f.lo, 1e6);
        if (!r.ok()) return r.error();
        *f.out = r.value();
      }
  }
  if (const Json* r = find_field(j, "feet_edge_rule")) {
    auto v = read_string(*r, child_path(path, "feet_edge_rule"));
    if (!v.ok()) return v.error();
    bool found = false;
    for (FeetEdgeRule k : {FeetEdgeRule::Authors, FeetEdgeRule::HurdleGap, FeetEdgeRule::Always})
      if (v.value() == to_string(k)) {
        s.feet_edge_rule = k;
        found = true;
      }
    if (!found)
      return make_error(ErrorCode::OutOfRange, child_path(path, "feet_edge_rule"),
                        "\"authors\", \"hurdle_gap\" or \"always\"", "\"" + v.value() + "\"");
  }
  if (const Json* r = find_field(j, "feet_edge_min_level")) {
    auto v = read_int(*r, child_path(path, "feet_edge_min_level"), 0, 1000);
    if (!v.ok()) return v.error();
    s.feet_edge_min_level = static_cast<Index>(v.value());
  }
  if (const Json* r = find_field(j, "only_positive")) {
    auto v = read_bool(*r, child_path(path, "only_positive"));
    if (!v.ok()) return v.error();
    s.only_positive = v.value();
  }
  if (Status st = validate(s); !st) return st.error();
  return s;
}

/// Reads a reward set from a JSON file (errors carry the file name).
inline Result<RewardSet> load_reward_set(const std::string& file) {
  auto doc = read_document(file);
  if (!doc.ok()) return doc.error();
  auto r = read_reward_set(doc.value());
  if (!r.ok()) {
    Error e = r.error();
    e.file = file;
    return e;
  }
  return r;
}

}  // namespace cmoe::io
