// SPDX-License-Identifier: BSD-3-Clause
// End to end: the cmoe_run tool on the checkpoint exported from PyTorch prints the twin's
// actions and gate weights, and names a bad observation line.
#include "../support/approx.hpp"
#include "../support/golden.hpp"

#include <doctest/doctest.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

using namespace cmoe;
using namespace cmoe::test;

#ifdef CMOE_RUN_PATH

namespace {
std::string run(const std::string& args, int& status) {
  std::string out;
  FILE* p = popen((std::string(CMOE_RUN_PATH) + " " + args + " 2>&1").c_str(), "r");
  REQUIRE(p != nullptr);
  char buf[4096];
  while (std::fgets(buf, sizeof buf, p)) out += buf;
  status = pclose(p);
  return out;
}
}  // namespace

TEST_CASE("cmoe_run prints the PyTorch twin's actions and gate weights") {
  const Json& g = golden("network.json")["exported"];
  const Matrix<double> obs = as_batch<double>(g["actor_obs"]);
  const std::string obs_path = std::string(CMOE_TEST_TMP_DIR) + "/cmoe_run_obs.txt";
  {
    std::ofstream f(obs_path);
    f << "# observations, one per line\n";
    f.precision(17);
    for (Index j = 0; j < obs.cols(); ++j) {
      for (Index i = 0; i < obs.rows(); ++i) f << (i ? ", " : "") << obs(i, j);
      f << "\n\n";
    }
  }
  int status = 0;
  const std::string out =
      run(std::string(CMOE_GOLDEN_DIR) + "/exported_small_cmoe.json " + obs_path, status);
  REQUIRE_MESSAGE(status == 0, out);
  const Matrix<double> mean = as_batch<double>(g["mean"]);
  const Matrix<double> gate = as_batch<double>(g["gate_weights"]);
  std::istringstream lines(out);
  std::string line;
  Index j = 0;
  while (std::getline(lines, line)) {
    std::istringstream ls(line);
    std::string word;
    ls >> word;
    REQUIRE(word == "action");
    Vector<double> a(mean.rows()), w(gate.rows());
    for (Index i = 0; i < a.size(); ++i) ls >> a(i);
    ls >> word;
    REQUIRE(word == "gate");
    for (Index i = 0; i < w.size(); ++i) ls >> w(i);
    REQUIRE(j < mean.cols());
    CHECK(rel_error(a, mean.col(j)) <= 1e-5);
    CHECK(rel_error(w, gate.col(j)) <= 1e-5);
    ++j;
  }
  CHECK(j == mean.cols());

  const std::string bad_path = std::string(CMOE_TEST_TMP_DIR) + "/cmoe_run_bad.txt";
  std::ofstream(bad_path) << "1 2 3\n";
  const std::string err =
      run(std::string(CMOE_GOLDEN_DIR) + "/exported_small_cmoe.json " + bad_path, status);
  CHECK(status != 0);
  CHECK(err.find("cmoe_run_bad.txt:1: expected 51 values") != std::string::npos);
}

#endif
