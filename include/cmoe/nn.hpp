// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// nn/: layers, activations, softmax, L2 normalisation, the diagonal Gaussian, Adam, gradient
/// clipping, the empirical normaliser, the tensor views they share and the bf16 / int8 kernels.

#include "cmoe/core.hpp"
#include "cmoe/nn/activation.hpp"
#include "cmoe/nn/adam.hpp"
#include "cmoe/nn/gaussian.hpp"
#include "cmoe/nn/grad_clip.hpp"
#include "cmoe/nn/linear.hpp"
#include "cmoe/nn/mlp.hpp"
#include "cmoe/nn/mse.hpp"
#include "cmoe/nn/normalize.hpp"
#include "cmoe/nn/normalizer.hpp"
#include "cmoe/nn/parameters.hpp"
#include "cmoe/nn/reduced_precision.hpp"
#include "cmoe/nn/softmax.hpp"
