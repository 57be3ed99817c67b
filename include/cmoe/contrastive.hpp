// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// contrastive/: Sinkhorn-Knopp and the swapped-prediction (SwAV) loss of CMoE.

#include "cmoe/contrastive/sinkhorn.hpp"
#include "cmoe/contrastive/swav_loss.hpp"
