// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// analysis/: gate activations recorded during evaluation, and the metrics of how specialised
/// a mixture's experts are (silhouette, normalised mutual information, entropy,
/// Jensen-Shannon divergence).

#include "cmoe/analysis/gate_recording.hpp"
#include "cmoe/analysis/specialisation.hpp"
