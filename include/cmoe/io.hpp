// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// io/: model files (JSON and MessagePack) with strict validation. The only area that
/// includes nlohmann/json.

#include "cmoe/io/benchmark_formats.hpp"
#include "cmoe/io/checkpoint_formats.hpp"
#include "cmoe/io/deploy_formats.hpp"
#include "cmoe/io/document.hpp"
#include "cmoe/io/fields.hpp"
#include "cmoe/io/model_file.hpp"
#include "cmoe/io/nn_formats.hpp"
#include "cmoe/io/policy_formats.hpp"
#include "cmoe/io/reward_formats.hpp"
#include "cmoe/io/tensor.hpp"
