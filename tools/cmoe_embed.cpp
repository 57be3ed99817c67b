// SPDX-License-Identifier: BSD-3-Clause
// cmoe_embed: a model file as a C++ header for controllers with no heap and no file system:
// the weights as one constant array (hexadecimal float literals: exact), the inference graph
// as constant tables (cmoe/deploy/embedded_policy.hpp), a `Policy` holding its scratch, and,
// for a policy file, its PolicySpec and test vector as constants (a controller can check the
// test vector at start-up).
//
//   cmoe_embed MODEL -o HEADER [--namespace NAME]
//
// MODEL is a policy file (kind "cmoe_policy") or an actor-critic file ("cmoe_actor_critic").

#include "cmoe/deploy/embedded_policy.hpp"
#include "cmoe/deploy/embedded_view.hpp"
#include "cmoe/io.hpp"

#include <cctype>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace {

int usage() {
  std::fprintf(stderr, "usage: cmoe_embed MODEL -o HEADER [--namespace NAME]\n");
  return 2;
}

const char* activation_name(cmoe::Activation a) {
  switch (a) {
    case cmoe::Activation::Identity: return "cmoe::Activation::Identity";
    case cmoe::Activation::ReLU: return "cmoe::Activation::ReLU";
    case cmoe::Activation::ELU: return "cmoe::Activation::ELU";
    case cmoe::Activation::Tanh: return "cmoe::Activation::Tanh";
  }
  return "cmoe::Activation::Identity";
}

std::string hex_float(float v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%af", static_cast<double>(v));
  return buf;
}

std::string number(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

bool valid_identifier(const std::string& s) {
  if (s.empty() || !(std::isalpha(static_cast<unsigned char>(s[0])) || s[0] == '_')) return false;
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) return false;
  return true;
}

// the weights in one array (each tensor from a 16-float boundary) and the tables that point in
struct Writer {
  std::ostringstream data, tables;
  std::size_t at = 0, n_linears = 0;
  std::vector<std::string> linear_refs;

  std::size_t add(const cmoe::Matrix<float>& m) {
    while (at % 16 != 0) {
      data << "0.0f,";
      ++at;
    }
    const std::size_t here = at;
    const float* p = m.data();
    for (cmoe::Index i = 0; i < m.size(); ++i) {
      data << hex_float(p[i]) << ((at + 1) % 8 == 0 ? ",\n" : ",");
      ++at;
    }
    return here;
  }
  std::size_t add(const cmoe::Vector<float>& v) {
    cmoe::Matrix<float> m = v;
    return add(m);
  }
  // "{kData + w, kData + b, n_out, n_in}"
  std::string linear(const cmoe::Linear<float>& L) {
    const std::size_t w = add(L.W), b = add(L.b);
    return "{kData + " + std::to_string(w) + ", kData + " + std::to_string(b) + ", " + std::to_string(L.n_out()) + ", " +
           std::to_string(L.n_in()) + "}";
  }
  // the layers into kLinears; "{kLinears + first, n, hidden, output}"
  std::string mlp(const cmoe::Mlp<float>& m) {
    const std::size_t first = linear_refs.size();
    for (const auto& L : m.layers) linear_refs.push_back(linear(L));
    return "{kLinears + " + std::to_string(first) + ", " + std::to_string(m.layers.size()) + ", " + activation_name(m.hidden) + ", " +
           activation_name(m.output) + "}";
  }
};

template <class T>
std::string list(const std::vector<T>& v) {
  std::string s;
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + v[i];
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  std::string in, out, ns;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-o" && i + 1 < argc) out = argv[++i];
    else if (a == "--namespace" && i + 1 < argc) ns = argv[++i];
    else if (a == "-h" || a == "--help") return usage(), 0;
    else if (!a.empty() && a[0] != '-' && in.empty()) in = a;
    else return usage();
  }
  if (in.empty() || out.empty()) return usage();
  if (ns.empty()) {
    std::string stem = in.substr(in.find_last_of('/') == std::string::npos ? 0 : in.find_last_of('/') + 1);
    stem = stem.substr(0, stem.find('.'));
    for (char& c : stem)
      if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
    ns = std::isdigit(static_cast<unsigned char>(stem.empty() ? '0' : stem[0])) ? "policy_" + stem : stem;
  }
  if (!valid_identifier(ns)) {
    std::fprintf(stderr, "--namespace: '%s' is not a C++ identifier\n", ns.c_str());
    return 2;
  }
  // a policy file, or failing that an actor-critic
  cmoe::PolicyPackage package;
  bool has_spec = false;
  auto policy = cmoe::io::load_policy(in);
  if (policy.ok()) {
    package = std::move(policy).value();
    has_spec = true;
  } else if (policy.error().code == cmoe::ErrorCode::Format && policy.error().path == "/kind") {
    auto ac = cmoe::io::load_model<cmoe::ActorCritic<float>>(in);
    if (!ac) {
      std::fprintf(stderr, "%s\n", ac.error().message().c_str());
      return 1;
    }
    package.network = std::move(ac).value();
  } else {
    std::fprintf(stderr, "%s\n", policy.error().message().c_str());
    return 1;
  }
  const cmoe::ActorCritic<float>& m = package.network;
  const cmoe::ObservationLayout L = m.layout();

  Writer w;
  const std::string state_encoder = w.mlp(m.state_estimator.encoder);
  const std::string state_mu = w.linear(m.state_estimator.fc_mu);
  const std::string state_velocity = w.linear(m.state_estimator.fc_explicit);
  const bool terrain = m.config.has_terrain_estimator();
  const std::string terrain_encoder = terrain ? w.mlp(m.terrain_estimator.encoder) : "{}";
  const std::string terrain_mu = terrain ? w.linear(m.terrain_estimator.fc_mu) : "{}";
  const std::string gate = m.config.has_gate() ? w.mlp(m.gate.net) : "{}";
  std::vector<std::string> experts;
  for (const auto& e : m.actors.experts) experts.push_back(w.mlp(e));

  std::ofstream f(out);
  f << "// SPDX-License-Identifier: BSD-3-Clause\n"
    << "// Generated by cmoe_embed from " << in.substr(in.find_last_of('/') == std::string::npos ? 0 : in.find_last_of('/') + 1)
    << "; do not edit. " << to_string(m.config.variant) << ", " << m.n_experts() << " experts, " << L.actor_size << " observations, "
    << m.config.observation.n_actions << " actions, " << w.at << " floats of weights.\n"
    << "#pragma once\n\n#include \"cmoe/deploy/embedded_policy.hpp\"\n\nnamespace " << ns << " {\n\n"
    << "alignas(64) inline constexpr float kData[] = {\n" << w.data.str() << "};\n\n"
    << "inline constexpr cmoe::EmbeddedLinear kLinears[] = {\n    " << list(w.linear_refs) << "};\n\n"
    << "inline constexpr cmoe::EmbeddedMlp kExperts[] = {\n    " << list(experts) << "};\n\n"
    << "inline constexpr cmoe::EmbeddedNetwork kNetwork = {\n    " << L.frame_size << ", " << L.history_size << ", " << L.n_heights
    << ", " << m.config.observation.n_actions << ",\n    " << state_encoder << ",\n    " << state_mu << ",\n    " << state_velocity
    << ",\n    " << terrain_encoder << ",\n    " << terrain_mu << ",\n    " << gate << ",\n    kExperts, " << experts.size()
    << "};\n\n";
  // (the scratch size by the runtime's own rule, over the loaded model's storage)
  f << "inline constexpr cmoe::Index kScratchSize = " << cmoe::embedded_scratch_size(cmoe::make_embedded_view(m).network) << ";\n\n";
  f << "/// The policy: act() gives the action mean (and the gate weights) for one actor observation.\n"
    << "/// No heap, no file system; the scratch lives in the object (place it in static storage).\n"
    << "struct Policy {\n"
    << "  static constexpr cmoe::Index kObservations = " << L.actor_size << ", kActions = " << m.config.observation.n_actions
    << ", kExperts = " << experts.size() << ";\n"
    << "  alignas(64) float scratch[kScratchSize] = {};\n"
    << "  void act(const float* observation, float* action, float* gate_weights = nullptr) noexcept {\n"
    << "    cmoe::embedded_act(kNetwork, scratch, observation, action, gate_weights);\n  }\n};\n";
  if (has_spec) {
    const cmoe::PolicySpec& s = package.spec;
    const cmoe::RobotDescription& r = s.robot;
    std::vector<std::string> names, q0, kp, kd, lo, hi;
    for (const auto& j : r.joints) {
      names.push_back("\"" + j.name + "\"");
      q0.push_back(number(j.default_position));
      kp.push_back(number(j.kp));
      kd.push_back(number(j.kd));
      lo.push_back(number(j.lower));
      hi.push_back(number(j.upper));
    }
    const cmoe::ObservationConfig& o = s.observation;
    f << "\n/// The PolicySpec (the policy's joint order).\n"
      << "inline constexpr const char* kJointNames[] = {" << list(names) << "};\n"
      << "inline constexpr double kDefaultPositions[] = {" << list(q0) << "};\n"
      << "inline constexpr double kKp[] = {" << list(kp) << "};\n"
      << "inline constexpr double kKd[] = {" << list(kd) << "};\n"
      << "inline constexpr double kLower[] = {" << list(lo) << "};\n"
      << "inline constexpr double kUpper[] = {" << list(hi) << "};\n"
      << "inline constexpr double kActionScale = " << number(r.action_scale) << ", kActionClip = " << number(r.action_clip)
      << ", kPolicyDt = " << number(r.policy_dt()) << ";\n"
      << "inline constexpr double kCommandLinVelScale = " << number(o.command_lin_vel_scale)
      << ", kCommandYawRateScale = " << number(o.command_yaw_rate_scale) << ", kAngVelScale = " << number(o.ang_vel_scale)
      << ", kGravityScale = " << number(o.gravity_scale) << ", kDofPosScale = " << number(o.dof_pos_scale)
      << ", kDofVelScale = " << number(o.dof_vel_scale) << ", kLastActionScale = " << number(o.action_scale)
      << ", kHeightScale = " << number(o.height_scale) << ", kObservationClip = " << number(s.observation_clip) << ";\n"
      << "inline constexpr cmoe::Index kHistory = " << o.history << ", kHeightRows = " << o.height_rows << ", kHeightCols = " << o.height_cols
      << ";  // heights x outer: index ix * kHeightCols + iy\n"
      << "inline constexpr double kMapXMin = " << number(s.map.x_min) << ", kMapYMin = " << number(s.map.y_min)
      << ", kMapDx = " << number(s.map.dx) << ", kMapDy = " << number(s.map.dy) << ";\n";
    if (!package.test.empty()) {
      std::vector<std::string> to, ta;
      for (cmoe::Index i = 0; i < package.test.observation.size(); ++i) to.push_back(hex_float(package.test.observation(i)));
      for (cmoe::Index i = 0; i < package.test.action.size(); ++i) ta.push_back(hex_float(package.test.action(i)));
      f << "\n/// The test vector: act(kTestObservation) gives kTestAction within kTestTolerance (1 + |a|).\n"
        << "inline constexpr float kTestObservation[] = {" << list(to) << "};\n"
        << "inline constexpr float kTestAction[] = {" << list(ta) << "};\n"
        << "inline constexpr double kTestTolerance = " << number(package.test.tolerance) << ";\n";
    }
  }
  f << "\n}  // namespace " << ns << "\n";
  f.close();
  if (!f) {
    std::fprintf(stderr, "%s: cannot write\n", out.c_str());
    return 1;
  }
  std::printf("wrote %s: namespace %s, %zu floats of weights, %zu layers, %s\n", out.c_str(), ns.c_str(), w.at, w.linear_refs.size(),
              has_spec ? "with its spec and test vector" : "no spec (an actor-critic file)");
  return 0;
}
