// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// estimators/: the β-VAE state estimator and the terrain autoencoder, with their losses.

#include "cmoe/estimators/state_estimator.hpp"
#include "cmoe/estimators/terrain_estimator.hpp"
