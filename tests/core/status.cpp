// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/core/status.hpp"

#include <doctest/doctest.h>

#include <string>
#include <vector>

using namespace cmoe;

TEST_CASE("Error message names file, path, expectation and finding") {
  Error e =
      make_error(ErrorCode::ShapeMismatch, "/tensors/0.weight/shape", "[128, 157]", "[128, 156]");
  e.file = "policy.json";
  CHECK(e.message() ==
        "policy.json: /tensors/0.weight/shape: shape mismatch: expected [128, 157], found [128, "
        "156]");
  Error bare = make_error(ErrorCode::Io, {}, {}, {}, "No such file or directory");
  CHECK(bare.message() == "cannot read (No such file or directory)");
  Error only_found = make_error(ErrorCode::Parse, "", "", "a truncated file");
  CHECK(only_found.message() == "parse error: found a truncated file");
}

TEST_CASE("every error code has its own name") {
  std::vector<std::string> names;
  for (int c = 0; c <= static_cast<int>(ErrorCode::TestVectorMismatch); ++c) {
    const std::string n = to_string(static_cast<ErrorCode>(c));
    CHECK(n != "error");
    for (const auto& other : names) CHECK(n != other);
    names.push_back(n);
  }
}

TEST_CASE("Status and Result") {
  Status ok;
  CHECK(ok.ok());
  CHECK(ok.message() == "ok");
  Status bad = make_error(ErrorCode::OutOfRange, "/lr", ">= 0", "-1");
  CHECK_FALSE(bad.ok());
  CHECK(bad.error().code == ErrorCode::OutOfRange);

  Result<int> v = 7;
  REQUIRE(v.ok());
  CHECK(v.value() == 7);
  CHECK(v.status().ok());
  Result<int> e = make_error(ErrorCode::NonFinite, "/x");
  CHECK_FALSE(e.ok());
  CHECK(e.error().code == ErrorCode::NonFinite);
  CHECK(e.status().error().path == "/x");

  Result<std::vector<int>> moved = std::vector<int>{1, 2, 3};
  std::vector<int> out = std::move(moved).value();
  CHECK(out.size() == 3);
}

#ifndef CMOE_NO_EXCEPTIONS
TEST_CASE("value_or_throw carries the error message") {
  Result<int> e = make_error(ErrorCode::Version, "/version", "1", "2");
  try {
    (void)std::move(e).value_or_throw();
    FAIL("expected an exception");
  } catch (const Exception& ex) {
    CHECK(std::string(ex.what()) == "/version: unsupported version: expected 1, found 2");
    CHECK(ex.error().code == ErrorCode::Version);
  }
  Result<int> v = 3;
  CHECK(std::move(v).value_or_throw() == 3);
  Status s = make_error(ErrorCode::Io);
  CHECK_THROWS_AS(s.throw_if_error(), Exception);
}
#endif
