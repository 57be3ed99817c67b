// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Training checkpoints. A checkpoint is an actor-critic model file (MessagePack) whose
/// metadata also holds what resuming needs, so every checkpoint is a model the other tools run:
///
///     "metadata": {"checkpoint": {
///        "version": 1, "iteration": 120, "learning_rate": 0.00081, "updates": 120,
///        "rng": {"s": [4 x uint64], "spare": 0.0, "has_spare": false},
///        "levels": [...], "env_rngs": [{"s": ...}, ...],        (the environments)
///        "run": {...},                                          (the trainer's own settings)
///        "optimizers": {"main" | "state_estimator" | "terrain_estimator":
///                       {"step": 120, "exp_avg": {name: tensor}, "exp_avg_sq": {name: tensor}}}}}
///
/// `restore_checkpoint` checks every field (types, ranges, the optimisers' tensor names and
/// shapes against the model's) before it changes anything: a checkpoint of another model, or a
/// damaged one, gives an error naming the field and leaves the optimiser as it was.

#include "cmoe/core/rng.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/io/document.hpp"
#include "cmoe/io/fields.hpp"
#include "cmoe/io/model_file.hpp"
#include "cmoe/io/policy_formats.hpp"
#include "cmoe/io/tensor.hpp"
#include "cmoe/nn/adam.hpp"
#include "cmoe/policy/actor_critic.hpp"
#include "cmoe/rl/cmoe_ppo.hpp"

#include <nlohmann/json.hpp>

#include <cstdint>  // uint64_t, int64_t
#include <limits>   // numeric_limits
#include <string>   // string
#include <utility>  // move
#include <vector>   // vector

namespace cmoe::io {

inline constexpr int kCheckpointVersion = 1;

/// What a checkpoint holds besides the model and its optimisers.
struct TrainingState {
  std::int64_t iteration = 0;          ///< iterations done
  Rng::State rng;                      ///< the trainer's random stream
  std::vector<Index> levels;           ///< every environment's curriculum level
  std::vector<Rng::State> env_rngs;    ///< and its random stream
  Json run = Json::object();           ///< the trainer's settings (free-form object)
};

namespace detail {
inline Json rng_json(const Rng::State& s) {
  return Json{{"s", Json::array({s.s[0], s.s[1], s.s[2], s.s[3]})}, {"spare", s.spare}, {"has_spare", s.has_spare}};
}
inline Result<Rng::State> rng_from_json(const Json& j, const std::string& path) {
  if (Status s = expect_object(j, path); !s) return s.error();
  if (Status s = check_keys(j, path, {"s", "spare", "has_spare"}); !s) return s.error();
  auto words = require_field(j, path, "s");
  if (!words) return words.error();
  const Json& w = *words.value();
  if (!w.is_array() || w.size() != 4)
    return make_error(ErrorCode::WrongType, child_path(path, "s"), "an array of 4 unsigned 64-bit integers", describe(w));
  Rng::State st;
  for (std::size_t k = 0; k < 4; ++k) {
    if (!w[k].is_number_unsigned() && !(w[k].is_number_integer() && w[k].get<std::int64_t>() >= 0))
      return make_error(ErrorCode::WrongType, child_path(child_path(path, "s"), k), "an unsigned 64-bit integer", describe(w[k]));
    st.s[k] = w[k].get<std::uint64_t>();
  }
  if (st.s[0] == 0 && st.s[1] == 0 && st.s[2] == 0 && st.s[3] == 0)
    return make_error(ErrorCode::OutOfRange, child_path(path, "s"), "not all zero (xoshiro's one bad state)", "all zero");
  auto spare = read_field(j, path, "spare", read_number, -1e300, 1e300);
  if (!spare) return spare.error();
  auto has = read_field(j, path, "has_spare", read_bool);
  if (!has) return has.error();
  st.spare = spare.value();
  st.has_spare = has.value();
  return st;
}

template <class S>
Json adam_json(const Adam<S>& a) {
  Json avg = Json::object(), sq = Json::object();
  for (std::size_t i = 0; i < a.names().size(); ++i) {
    const Matrix<S>& m = a.exp_avg()[i];
    const Matrix<S>& v = a.exp_avg_sq()[i];
    TensorView<const S> tm{a.names()[i], m.data(), m.rows(), m.cols(), m.cols() == 1 ? 1 : 2};
    TensorView<const S> tv{a.names()[i], v.data(), v.rows(), v.cols(), m.cols() == 1 ? 1 : 2};
    avg[a.names()[i]] = tensor_binary_json(tm);
    sq[a.names()[i]] = tensor_binary_json(tv);
  }
  return Json{{"step", a.step_count()}, {"exp_avg", avg}, {"exp_avg_sq", sq}};
}

// reads an optimiser's state into fresh matrices shaped like `a`'s; `a` is not touched
template <class S>
Status adam_from_json(const Json& j, const std::string& path, const Adam<S>& a, std::int64_t& step,
                      std::vector<Matrix<S>>& avg, std::vector<Matrix<S>>& sq) {
  if (Status s = expect_object(j, path); !s) return s;
  if (Status s = check_keys(j, path, {"step", "exp_avg", "exp_avg_sq"}); !s) return s;
  auto st = read_field(j, path, "step", read_int, 0, std::numeric_limits<std::int64_t>::max() / 2);
  if (!st) return st.error();
  step = st.value();
  for (int which = 0; which < 2; ++which) {
    const char* key = which == 0 ? "exp_avg" : "exp_avg_sq";
    auto f = require_field(j, path, key);
    if (!f) return f.error();
    const Json& ts = *f.value();
    const std::string tpath = child_path(path, key);
    if (Status s = expect_object(ts, tpath); !s) return s;
    if (ts.size() != a.names().size())
      return make_error(ErrorCode::SizeMismatch, tpath, std::to_string(a.names().size()) + " tensors", std::to_string(ts.size()));
    std::vector<Matrix<S>>& out = which == 0 ? avg : sq;
    out.clear();
    for (std::size_t i = 0; i < a.names().size(); ++i) {
      const Matrix<S>& like = a.exp_avg()[i];
      const Json* t = find_field(ts, a.names()[i]);
      if (t == nullptr)
        return make_error(ErrorCode::MissingTensor, child_path(tpath, a.names()[i]), "the model's tensor", "nothing");
      out.push_back(Matrix<S>::Zero(like.rows(), like.cols()));
      TensorView<S> v{a.names()[i], out.back().data(), like.rows(), like.cols(), like.cols() == 1 ? 1 : 2};
      if (Status s = read_tensor(*t, child_path(tpath, a.names()[i]), v, LoadOptions{}); !s) return s;
      if (which == 1 && (out.back().array() < S(0)).any())
        return make_error(ErrorCode::OutOfRange, child_path(tpath, a.names()[i]), "second moments >= 0", "a negative value");
    }
  }
  return {};
}
}  // namespace detail

/// Writes a checkpoint of `model` and `ppo` with `state` (always MessagePack, whatever the
/// extension: the optimisers' moments are binary).
inline Status save_checkpoint(const std::string& path, const ActorCritic<float>& model, const CmoePpo<float>& ppo,
                              const TrainingState& state) {
  if (!state.run.is_object()) return make_error(ErrorCode::WrongType, "run", "an object", describe(state.run), path);
  if (state.levels.size() != state.env_rngs.size())
    return make_error(ErrorCode::SizeMismatch, "levels/env_rngs", "one level per stream",
                      std::to_string(state.levels.size()) + " / " + std::to_string(state.env_rngs.size()), path);
  Json envs = Json::array();
  for (const Rng::State& r : state.env_rngs) envs.push_back(detail::rng_json(r));
  Json opt = Json::object();
  opt["main"] = detail::adam_json(ppo.optimizer());
  if (!ppo.state_estimator_optimizer().names().empty()) opt["state_estimator"] = detail::adam_json(ppo.state_estimator_optimizer());
  if (!ppo.terrain_estimator_optimizer().names().empty())
    opt["terrain_estimator"] = detail::adam_json(ppo.terrain_estimator_optimizer());
  Json ck = {{"version", kCheckpointVersion},
             {"iteration", state.iteration},
             {"learning_rate", ppo.learning_rate()},
             {"updates", ppo.updates()},
             {"rng", detail::rng_json(state.rng)},
             {"levels", state.levels},
             {"env_rngs", envs},
             {"run", state.run},
             {"optimizers", opt}};
  return save_model(model, path, Encoding::MessagePack, Json{{"checkpoint", ck}});
}

/// Reads the checkpoint at `path` into `ppo` (built for the checkpoint's model: load that with
/// load_model<ActorCritic<float>>(path) first) and `state`. Nothing changes on an error.
inline Status restore_checkpoint(const std::string& path, CmoePpo<float>& ppo, TrainingState& state,
                                 const LoadOptions& lo = {}) {
  auto md = read_metadata(path, lo);
  if (!md) return md.error();
  auto err = [&path](Error e) { return cmoe::io::detail::in_file(std::move(e), path); };
  const Json* ckp = find_field(md.value(), "checkpoint");
  if (ckp == nullptr) return err(make_error(ErrorCode::MissingField, "/metadata/checkpoint", "a training checkpoint", "a model file without one"));
  const Json& ck = *ckp;
  const std::string base = "/metadata/checkpoint";
  if (Status s = expect_object(ck, base); !s) return err(s.error());
  if (Status s = check_keys(ck, base, {"version", "iteration", "learning_rate", "updates", "rng", "levels", "env_rngs", "run", "optimizers"}); !s)
    return err(s.error());
  auto ver = read_field(ck, base, "version", read_int, kCheckpointVersion, kCheckpointVersion);
  if (!ver) return err(ver.error());
  TrainingState st;
  auto it = read_field(ck, base, "iteration", read_int, 0, std::int64_t(1) << 40);
  if (!it) return err(it.error());
  st.iteration = it.value();
  auto lr = read_field(ck, base, "learning_rate", read_number, 1e-12, 10.0);
  if (!lr) return err(lr.error());
  auto up = read_field(ck, base, "updates", read_int, 0, std::int64_t(1) << 40);
  if (!up) return err(up.error());
  auto rf = require_field(ck, base, "rng");
  if (!rf) return err(rf.error());
  auto rng = detail::rng_from_json(*rf.value(), child_path(base, "rng"));
  if (!rng) return err(rng.error());
  st.rng = rng.value();
  auto lv = read_field(ck, base, "levels", read_index_list, 0, std::size_t(1) << 20, 0, 1 << 20);
  if (!lv) return err(lv.error());
  st.levels = lv.value();
  auto ef = require_field(ck, base, "env_rngs");
  if (!ef) return err(ef.error());
  const Json& envs = *ef.value();
  if (!envs.is_array() || envs.size() != st.levels.size())
    return err(make_error(ErrorCode::WrongType, child_path(base, "env_rngs"), std::to_string(st.levels.size()) + " generator states",
                          describe(envs)));
  for (std::size_t e = 0; e < envs.size(); ++e) {
    auto r = detail::rng_from_json(envs[e], child_path(child_path(base, "env_rngs"), e));
    if (!r) return err(r.error());
    st.env_rngs.push_back(r.value());
  }
  auto run = require_field(ck, base, "run");
  if (!run) return err(run.error());
  if (!run.value()->is_object()) return err(make_error(ErrorCode::WrongType, child_path(base, "run"), "an object", describe(*run.value())));
  st.run = *run.value();
  auto of = require_field(ck, base, "optimizers");
  if (!of) return err(of.error());
  const Json& opts = *of.value();
  const std::string opath = child_path(base, "optimizers");
  if (Status s = expect_object(opts, opath); !s) return err(s.error());
  if (Status s = check_keys(opts, opath, {"main", "state_estimator", "terrain_estimator"}); !s) return err(s.error());
  struct Loaded {
    Adam<float>* adam;
    std::int64_t step = 0;
    std::vector<Matrix<float>> avg, sq;
  };
  std::vector<Loaded> loaded;
  const std::pair<const char*, Adam<float>*> which[] = {{"main", &ppo.optimizer()},
                                                        {"state_estimator", &ppo.state_estimator_optimizer()},
                                                        {"terrain_estimator", &ppo.terrain_estimator_optimizer()}};
  for (const auto& [name, adam] : which) {
    const Json* j = find_field(opts, name);
    if (adam->names().empty()) {
      if (j != nullptr)
        return err(make_error(ErrorCode::UnknownField, child_path(opath, name), "no such optimiser for this model", "one"));
      continue;
    }
    if (j == nullptr) return err(make_error(ErrorCode::MissingField, child_path(opath, name), "the optimiser's state", "nothing"));
    Loaded l{adam, 0, {}, {}};
    if (Status s = detail::adam_from_json(*j, child_path(opath, name), *adam, l.step, l.avg, l.sq); !s) return err(s.error());
    loaded.push_back(std::move(l));
  }
  // everything read: apply
  for (Loaded& l : loaded) {
    l.adam->exp_avg() = std::move(l.avg);
    l.adam->exp_avg_sq() = std::move(l.sq);
    l.adam->set_step_count(l.step);
  }
  ppo.set_learning_rate(lr.value());
  ppo.set_updates(up.value());
  state = std::move(st);
  return {};
}

}  // namespace cmoe::io
