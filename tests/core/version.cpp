// SPDX-License-Identifier: BSD-3-Clause
#include "cmoe/version.hpp"

#include <doctest/doctest.h>

#include <string>

TEST_CASE("the header's version is the CMake project's version") {
  CHECK(std::string(cmoe::version()) == CMOE_PROJECT_VERSION);
  CHECK(std::string(CMOE_VERSION_STRING) == std::to_string(CMOE_VERSION_MAJOR) + "." +
                                                std::to_string(CMOE_VERSION_MINOR) + "." +
                                                std::to_string(CMOE_VERSION_PATCH));
}
