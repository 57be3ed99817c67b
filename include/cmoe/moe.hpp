// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// moe/: the softmax gate and the mixture of experts, with expert ablation.

#include "cmoe/moe/gate.hpp"
#include "cmoe/moe/mixture.hpp"
