// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Gate activations recorded during evaluation: a `GateRecorder` gives each benchmark thread a
/// gate matrix for `model_controller` to fill and an observer that copies each robot's column,
/// with its label, position and time, into that thread's log; `log()` merges the threads' logs
/// in (terrain, robot, step) order, so a recording does not depend on the thread count.
/// `write_gate_log_csv` writes it for the plots (tools/plot_analysis.py):
///
///     label,robot,time,x,y,w0,...,w{N-1}
///
/// Labels: a benchmark's terrain (`terrain_labels`) or a course's segment under the robot
/// (`course_labels`).
///
///   GateRecorder rec(model.n_experts(), c.threads, terrain_labels(c), label_by_terrain());
///   auto make = [&](Index t) { return model_controller(model, batch, {}, rec.gates(t)); };
///   run_benchmark(c, make, {}, rec.observer());
///   GateLog g = rec.log();
///
/// (`model_controller` and `run_benchmark` are sim/benchmark.hpp's; this header needs only the
/// report's types, sim/benchmark_report.hpp.)

#include "cmoe/analysis/specialisation.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/sim/benchmark_report.hpp"
#include "cmoe/terrain/generators.hpp"

#include <algorithm>   // sort
#include <cstdio>      // snprintf
#include <functional>  // function
#include <memory>      // shared_ptr
#include <ostream>     // ostream
#include <string>      // string
#include <tuple>       // tie
#include <vector>      // vector

namespace cmoe {

/// Maps a benchmark step to a label index.
using StepLabel = std::function<int(const BenchmarkStep&)>;

/// Labels for a benchmark's terrains, in its order, and the step's terrain as its label.
inline std::vector<std::string> terrain_labels(const BenchmarkConfig& c) {
  std::vector<std::string> n;
  for (TerrainType t : c.terrains) n.emplace_back(to_string(t));
  return n;
}
inline StepLabel label_by_terrain() {
  return [](const BenchmarkStep& s) { return static_cast<int>(s.terrain_index); };
}

/// The paper's mixed course's segment names (paper_mixed_course()).
inline std::vector<std::string> paper_course_labels() { return {"hurdle", "slope", "stairs_down", "gap"}; }
/// The segment under the robot as its label (segment starts along x: CourseRun::segment_x).
inline StepLabel label_by_segment(std::vector<double> segment_x) {
  return [x = std::move(segment_x)](const BenchmarkStep& s) { return static_cast<int>(course_segment_at(x, s.position.x())); };
}

class GateRecorder {
 public:
  /// `threads`: at least the benchmark's thread count; `every`: record every k-th policy step.
  GateRecorder(Index n_experts, Index threads, std::vector<std::string> label_names, StepLabel label, Index every = 1)
      : st_(std::make_shared<State>()) {
    st_->n_experts = std::max<Index>(1, n_experts);
    st_->every = std::max<Index>(1, every);
    st_->names = std::move(label_names);
    st_->label = std::move(label);
    st_->per_thread.resize(static_cast<std::size_t>(std::max<Index>(1, threads)));
    for (Thread& t : st_->per_thread) t.log.n_experts = st_->n_experts;
  }

  /// The gate matrix thread `t`'s controller fills (model_controller's `gates`).
  Matrix<float>* gates(Index t) { return &thread(t).gates; }

  /// The observer for run_benchmark / run_course. A step whose controller left no gate column
  /// for it (a controller without `gates`, a thread beyond the recorder's) is not recorded.
  BenchmarkObserver observer() {
    std::shared_ptr<State> st = st_;
    return [st](const BenchmarkStep& s) {
      if (s.thread < 0 || static_cast<std::size_t>(s.thread) >= st->per_thread.size()) return;
      if (s.step % st->every != 0) return;
      Thread& t = st->per_thread[static_cast<std::size_t>(s.thread)];
      if (s.column < 0 || s.column >= t.gates.cols() || t.gates.rows() != st->n_experts) return;
      const int lab = st->label ? st->label(s) : 0;
      if (lab < 0 || static_cast<std::size_t>(lab) >= st->names.size()) return;
      t.log.add(lab, s.robot, s.time, s.position.x(), s.position.y(), t.gates.col(s.column).data());
      t.keys.push_back({s.terrain_index, s.robot, s.step});
    };
  }

  /// Everything recorded so far, in (terrain, robot, step) order.
  GateLog log() const {
    struct Ref {
      Key k;
      std::size_t thread, i;
    };
    std::vector<Ref> all;
    for (std::size_t t = 0; t < st_->per_thread.size(); ++t)
      for (std::size_t i = 0; i < st_->per_thread[t].keys.size(); ++i) all.push_back({st_->per_thread[t].keys[i], t, i});
    std::sort(all.begin(), all.end(), [](const Ref& a, const Ref& b) {
      return std::tie(a.k.terrain, a.k.robot, a.k.step) < std::tie(b.k.terrain, b.k.robot, b.k.step);
    });
    GateLog g;
    g.n_experts = st_->n_experts;
    g.label_names = st_->names;
    for (const Ref& r : all) {
      const GateLog& src = st_->per_thread[r.thread].log;
      g.add(src.label[r.i], src.robot[r.i], src.time[r.i], src.x[r.i], src.y[r.i],
            &src.weights[r.i * static_cast<std::size_t>(src.n_experts)]);
    }
    return g;
  }
  /// Forgets what was recorded (between runs).
  void clear() {
    for (Thread& t : st_->per_thread) {
      t.log = GateLog{};
      t.log.n_experts = st_->n_experts;
      t.keys.clear();
    }
  }

 private:
  struct Key {
    Index terrain, robot, step;
  };
  struct Thread {
    Matrix<float> gates;
    GateLog log;
    std::vector<Key> keys;
  };
  struct State {
    Index n_experts = 1, every = 1;
    std::vector<std::string> names;
    StepLabel label;
    std::vector<Thread> per_thread;
  };
  Thread& thread(Index t) { return st_->per_thread[static_cast<std::size_t>(std::clamp<Index>(t, 0, static_cast<Index>(st_->per_thread.size()) - 1))]; }
  std::shared_ptr<State> st_;
};

/// Writes a log as CSV (see the file comment); labels by name. Errors: an inconsistent log, a
/// stream that fails.
inline Status write_gate_log_csv(const GateLog& g, std::ostream& out) {
  if (Status s = validate(g); !s) return s;
  out << "label,robot,time,x,y";
  for (Index e = 0; e < g.n_experts; ++e) out << ",w" << e;
  out << "\n";
  char buf[64];
  for (Index s = 0; s < g.size(); ++s) {
    const std::size_t i = static_cast<std::size_t>(s);
    out << g.label_names[static_cast<std::size_t>(g.label[i])] << ',' << g.robot[i];
    for (double v : {g.time[i], g.x[i], g.y[i]}) {
      std::snprintf(buf, sizeof buf, ",%.4f", v);
      out << buf;
    }
    for (Index e = 0; e < g.n_experts; ++e) {
      std::snprintf(buf, sizeof buf, ",%.6g", static_cast<double>(g.weights[i * static_cast<std::size_t>(g.n_experts) + static_cast<std::size_t>(e)]));
      out << buf;
    }
    out << '\n';
  }
  if (!out) return make_error(ErrorCode::Io, "gate log", "a writable stream", "write failed");
  return {};
}

}  // namespace cmoe
