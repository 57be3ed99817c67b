// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The tools' --harness NAME=VALUE and --gait NAME=VALUE: one HarnessConfig or
// ScriptedGaitConfig parameter by name.

#include "cmoe/sim/kinematic_harness.hpp"
#include "cmoe/sim/scripted_gait.hpp"
#include "tool_args.hpp"

#include <cstdio>
#include <string>

namespace cmoe_tools {

/// Sets the parameter `kv` (NAME=VALUE, cmoe::set_harness_parameter's names) in `hc`; false
/// with a message on stderr if it is not one. The name and value go to `name` and `value`.
inline bool parse_harness_override(const std::string& kv, cmoe::HarnessConfig& hc, std::string& name, double& value) {
  if (!parse_name_value(kv, name, value)) {
    std::fprintf(stderr, "--harness: expected NAME=VALUE, got '%s'\n", kv.c_str());
    return false;
  }
  if (const cmoe::Status s = cmoe::set_harness_parameter(hc, name, value); !s) {
    std::fprintf(stderr, "--harness: %s\n", s.message().c_str());
    return false;
  }
  return true;
}

/// Sets the gait parameter `kv` (NAME=VALUE, cmoe::set_gait_parameter's names) in `gc`; false
/// with a message on stderr (naming `option`) if it is not one.
inline bool parse_gait_override(const char* option, const std::string& kv, cmoe::ScriptedGaitConfig& gc, std::string& name,
                                double& value) {
  if (!parse_name_value(kv, name, value)) {
    std::fprintf(stderr, "%s: expected NAME=VALUE, got '%s'\n", option, kv.c_str());
    return false;
  }
  if (const cmoe::Status s = cmoe::set_gait_parameter(gc, name, value); !s) {
    std::fprintf(stderr, "%s: %s\n", option, s.message().c_str());
    return false;
  }
  return true;
}

}  // namespace cmoe_tools
