# SPDX-License-Identifier: BSD-3-Clause
add_subdirectory(model_roundtrip)
