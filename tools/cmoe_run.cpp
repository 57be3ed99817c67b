// SPDX-License-Identifier: BSD-3-Clause
// Runs a cmoe actor-critic file (or a policy file) on actor observations and prints, per observation, the action
// mean and the gate weights: the quickest way to check an exported policy against PyTorch.
//
//     cmoe_run MODEL [OBSERVATIONS|-] [--json] [--ablate I] [--renormalize]
//
// OBSERVATIONS is a text file (or "-" / nothing for stdin) with one actor observation per line:
// numbers separated by white space or commas; blank lines and lines starting with '#' are
// skipped. Output: "action a_1 ... a_n gate w_1 ... w_k" per line, or one JSON object per line
// with --json ({"action": [...], "gate": [...]}). --ablate I removes expert I (the paper's
// ablation), --renormalize rescales the remaining weights. Exit status 0, 1 on a bad model or
// observation (the message names the line), 2 on usage errors.
#include <cmoe/io/deploy_formats.hpp>
#include <cmoe/io/policy_formats.hpp>
#include <cmoe/policy/actor_critic.hpp>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

namespace {

int usage() {
  std::fprintf(stderr,
               "usage: cmoe_run MODEL [OBSERVATIONS|-] [--json] [--ablate I] [--renormalize]\n");
  return 2;
}

// Parses one line of numbers; false with a message on anything that is not a finite number.
bool parse_line(const std::string& line, std::vector<float>& out, std::string& why) {
  out.clear();
  const char* p = line.c_str();
  while (*p) {
    while (*p == ' ' || *p == '\t' || *p == ',' || *p == '\r') ++p;
    if (!*p) break;
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(p, &end);
    if (end == p) {
      why = std::string("not a number: \"") + std::string(p).substr(0, 20) + "\"";
      return false;
    }
    if (!std::isfinite(v) || errno == ERANGE) {
      why = "value " + std::to_string(out.size() + 1) + " is not a finite float";
      return false;
    }
    out.push_back(static_cast<float>(v));
    p = end;
  }
  return true;
}

void print_row(const char* label, const float* v, cmoe::Index n, bool json) {
  if (json)
    std::printf("\"%s\": [", label);
  else
    std::printf("%s", label);
  for (cmoe::Index i = 0; i < n; ++i) {
    if (json)
      std::printf("%s%.9g", i ? ", " : "", static_cast<double>(v[i]));
    else
      std::printf(" %.9g", static_cast<double>(v[i]));
  }
  if (json) std::printf("]");
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> pos;
  bool json = false;
  cmoe::ExpertAblation ablation;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--json") {
      json = true;
    } else if (a == "--renormalize") {
      ablation.renormalize = true;
    } else if (a == "--ablate" && i + 1 < argc) {
      char* end = nullptr;
      ablation.drop = std::strtol(argv[++i], &end, 10);
      if (*end != '\0' || ablation.drop < 0) return usage();
    } else if (a == "-h" || a == "--help") {
      usage();
      return 0;
    } else if (a.size() > 1 && a[0] == '-' && a != "-") {
      return usage();
    } else {
      pos.push_back(a);
    }
  }
  if (pos.empty() || pos.size() > 2) return usage();

  auto loaded = cmoe::io::load_network(pos[0]);
  if (!loaded) {
    std::fprintf(stderr, "%s\n", loaded.error().message().c_str());
    return 1;
  }
  const cmoe::ActorCritic<float>& model = loaded.value();
  if (ablation.drop >= model.n_experts()) {
    std::fprintf(stderr, "--ablate %ld: the model has %ld experts\n",
                 static_cast<long>(ablation.drop), static_cast<long>(model.n_experts()));
    return 2;
  }
  const cmoe::Index n_obs = model.layout().actor_size;
  auto ws = cmoe::make_workspace(model, 1, cmoe::WorkspaceKind::Inference);

  std::ifstream file;
  std::istream* in = &std::cin;
  const std::string source = pos.size() == 2 ? pos[1] : "-";
  if (source != "-") {
    file.open(source);
    if (!file) {
      std::fprintf(stderr, "%s: %s\n", source.c_str(), std::strerror(errno));
      return 1;
    }
    in = &file;
  }
  std::string line, why;
  std::vector<float> values;
  long line_no = 0;
  while (std::getline(*in, line)) {
    ++line_no;
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    if (!parse_line(line, values, why)) {
      std::fprintf(stderr, "%s:%ld: %s\n", source.c_str(), line_no, why.c_str());
      return 1;
    }
    if (static_cast<cmoe::Index>(values.size()) != n_obs) {
      std::fprintf(stderr,
                   "%s:%ld: expected %ld values (the model's actor observation), found %zu\n",
                   source.c_str(), line_no, static_cast<long>(n_obs), values.size());
      return 1;
    }
    const Eigen::Map<const cmoe::Vector<float>> obs(values.data(), n_obs);
    const cmoe::Vector<float> mean = cmoe::act(model, ws, obs, ablation);
    const cmoe::Vector<float> gate = cmoe::gate_weights(ws);
    if (json) std::printf("{");
    print_row("action", mean.data(), mean.size(), json);
    std::printf(json ? ", " : " ");
    print_row("gate", gate.data(), gate.size(), json);
    std::printf(json ? "}\n" : "\n");
  }
  return 0;
}
