// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The tools' --harness NAME=VALUE and --gait NAME=VALUE: one HarnessConfig or
// ScriptedGaitConfig parameter by name; the gait expert's label options.

#include "cmoe/sim/gait_expert.hpp"
#include "cmoe/sim/kinematic_harness.hpp"
#include "cmoe/sim/scripted_gait.hpp"
#include "tool_args.hpp"

#include <cstdio>
#include <string>

namespace cmoe_tools {

/// Sets the parameter `kv` (NAME=VALUE) of `config` with `set` (cmoe::set_harness_parameter or
/// cmoe::set_gait_parameter); false with a message on stderr naming `option` if it is not one.
/// The name and value go to `name` and `value`.
template <class Config, class Setter>
inline bool parse_parameter_override(const char* option, const std::string& kv, Config& config, Setter&& set,
                                     std::string& name, double& value) {
  if (!parse_name_value(kv, name, value)) {
    std::fprintf(stderr, "%s: expected NAME=VALUE, got '%s'\n", option, kv.c_str());
    return false;
  }
  if (const cmoe::Status s = set(config, name, value); !s) {
    std::fprintf(stderr, "%s: %s\n", option, s.message().c_str());
    return false;
  }
  return true;
}

/// --harness NAME=VALUE: a HarnessConfig parameter (cmoe::set_harness_parameter's names).
inline bool parse_harness_override(const std::string& kv, cmoe::HarnessConfig& hc, std::string& name, double& value) {
  return parse_parameter_override("--harness", kv, hc, cmoe::set_harness_parameter, name, value);
}

/// `option` NAME=VALUE: a ScriptedGaitConfig parameter (cmoe::set_gait_parameter's names).
inline bool parse_gait_override(const char* option, const std::string& kv, cmoe::ScriptedGaitConfig& gc, std::string& name,
                                double& value) {
  return parse_parameter_override(option, kv, gc, cmoe::set_gait_parameter, name, value);
}

/// The gait expert's label options at argv[i] (advancing i past the value): --expert-label
/// torque|targets|shooting, --expert-label-bandwidth W, --expert-smoothing S and
/// --expert-label-delay 0|1, into `c`'s label, label_bandwidth, label_smoothing and
/// label_after_delay. True when taken; `bad` is set (with a message on stderr
/// naming the option) when the value is missing, not a label kind or not a number. The ranges
/// are validate(GaitExpertConfig)'s.
inline bool parse_expert_label_option(int argc, char** argv, int& i, cmoe::GaitExpertConfig& c, bool& bad) {
  const std::string a = argv[i];
  if (a != "--expert-label" && a != "--expert-label-bandwidth" && a != "--expert-smoothing" &&
      a != "--expert-label-delay")
    return false;
  if (i + 1 >= argc) {
    std::fprintf(stderr, "%s: needs a value\n", a.c_str());
    bad = true;
    return true;
  }
  const char* v = argv[++i];
  if (a == "--expert-label") {
    if (!cmoe::expert_label_from_string(v, c.label)) {
      std::fprintf(stderr, "--expert-label: torque, targets or shooting, not '%s'\n", v);
      bad = true;
    }
    return true;
  }
  if (a == "--expert-label-delay") {
    const std::string b = v;
    if (b != "0" && b != "1") {
      std::fprintf(stderr, "--expert-label-delay: 0 or 1, not '%s'\n", v);
      bad = true;
    }
    c.label_after_delay = b == "1";
    return true;
  }
  double x = 0;
  if (!parse_number(v, x)) {
    std::fprintf(stderr, "%s: a number, not '%s'\n", a.c_str(), v);
    bad = true;
    return true;
  }
  (a == "--expert-label-bandwidth" ? c.label_bandwidth : c.label_smoothing) = x;
  return true;
}

}  // namespace cmoe_tools
