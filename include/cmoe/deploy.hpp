// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// deploy/: what a robot's control software includes: the PolicySpec a policy carries and the
/// real-time controller that turns raw measurements into PD targets.

#include "cmoe/deploy/controller.hpp"
#include "cmoe/deploy/embedded_policy.hpp"
#include "cmoe/deploy/embedded_view.hpp"
#include "cmoe/deploy/handoff.hpp"
#include "cmoe/deploy/policy_package.hpp"
#include "cmoe/deploy/policy_spec.hpp"
