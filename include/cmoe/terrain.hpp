// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// terrain/: heightfields and their read-outs, the robot-centric elevation map, the height-noise
/// models.

#include "cmoe/terrain/elevation_map.hpp"
#include "cmoe/terrain/height_noise.hpp"
#include "cmoe/terrain/heightfield.hpp"
#include "cmoe/terrain/curriculum.hpp"
#include "cmoe/terrain/generators.hpp"
#include "cmoe/terrain/image.hpp"
