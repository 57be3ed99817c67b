// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// The terrain curriculum: a grid of tiles, rows = difficulty levels, columns = terrain types,
/// and the level rule the authors use (humanoid_terrain / legged_robot's
/// _update_terrain_curriculum):
///
///   promote one level  if the distance walked in the episode > promote_fraction c_x T
///   demote one level   if it is < demote_fraction c_x T           (0.8 and 0.4, T = 20 s)
///   an environment promoted beyond the top level goes to a random level (legged_gym), and levels
///   never go below 0.
///
/// Level k of n has difficulty k / (n - 1), so the top row reaches the table's hard end
/// (legged_gym's k / n never does).

#include "cmoe/core/config.hpp"
#include "cmoe/core/rng.hpp"
#include "cmoe/core/status.hpp"
#include "cmoe/core/types.hpp"
#include "cmoe/terrain/generators.hpp"
#include "cmoe/terrain/heightfield.hpp"

#include <cmath>     // isfinite, lround, abs
#include <cstdint>   // uint64_t
#include <iterator>  // begin, end
#include <string>  // to_string
#include <vector>  // vector

namespace cmoe {

struct CurriculumConfig {
  Index n_levels = 10;
  std::vector<TerrainType> types = std::vector<TerrainType>(std::begin(kPaperTerrains), std::end(kPaperTerrains));
  double promote_fraction = 0.8;
  double demote_fraction = 0.4;
  double episode_seconds = 20.0;
  Index max_init_level = 5;  ///< environments start at a level in [0, max_init_level]
};

inline Status validate(const CurriculumConfig& c) {
  if (c.n_levels < 1 || c.n_levels > 1000)
    return make_error(ErrorCode::OutOfRange, "n_levels", "in [1, 1000]", std::to_string(c.n_levels));
  if (c.types.empty()) return make_error(ErrorCode::InvalidArgument, "types", "at least one", "none");
  if (!(c.demote_fraction >= 0 && c.promote_fraction > c.demote_fraction && std::isfinite(c.promote_fraction)))
    return make_error(ErrorCode::OutOfRange, "promote_fraction", "> demote_fraction >= 0",
                      std::to_string(c.promote_fraction));
  if (!(c.episode_seconds > 0))
    return make_error(ErrorCode::OutOfRange, "episode_seconds", "> 0", std::to_string(c.episode_seconds));
  if (c.max_init_level < 0)
    return make_error(ErrorCode::OutOfRange, "max_init_level", ">= 0", std::to_string(c.max_init_level));
  return {};
}

/// Difficulty of level k.
inline double level_difficulty(Index level, Index n_levels) noexcept {
  return n_levels <= 1 ? 1.0 : static_cast<double>(level) / static_cast<double>(n_levels - 1);
}

/// The next level of an environment after an episode in which it walked `distance` metres with
/// forward command `command_x` (m/s).
inline Index next_terrain_level(Index level, double distance, double command_x,
                                const CurriculumConfig& c, Rng& rng) noexcept {
  const double target = std::abs(command_x) * c.episode_seconds;
  if (!std::isfinite(distance)) return level > 0 ? level - 1 : 0;
  if (distance > c.promote_fraction * target) {
    if (level + 1 >= c.n_levels) return static_cast<Index>(rng.uniform_int(static_cast<std::uint64_t>(c.n_levels)));
    return level + 1;
  }
  if (distance < c.demote_fraction * target) return level > 0 ? level - 1 : 0;
  return level;
}

/// The whole curriculum as one heightfield: tile (level, column) at x = level length,
/// y = column width, each generated at its level's difficulty.
struct CurriculumGrid {
  Heightfield field;
  CurriculumConfig config;
  TerrainTileConfig tile;
  std::vector<TerrainFeatures> features;  ///< level-major: [level * n_types + column]

  /// Where an episode on tile (level, column) starts: the middle of its start platform.
  void origin(Index level, Index column, double& x, double& y) const noexcept {
    x = static_cast<double>(level) * tile.length + tile.start_platform / 2;
    y = (static_cast<double>(column) + 0.5) * tile.width;
  }
  /// The tile under a world point (clamped to the grid).
  void tile_at(double x, double y, Index& level, Index& column) const noexcept {
    const auto clampi = [](double v, Index n) {
      if (!(v >= 0)) return Index(0);
      const auto k = static_cast<Index>(v);
      return k >= n ? n - 1 : k;
    };
    level = clampi(x / tile.length, config.n_levels);
    column = clampi(y / tile.width, static_cast<Index>(config.types.size()));
  }
};

inline CurriculumGrid make_curriculum_grid(const CurriculumConfig& c, const TerrainTileConfig& tile, Rng& rng) {
  CMOE_ASSERT(validate(c).ok() && validate(tile).ok(), "make_curriculum_grid: invalid config");
  CurriculumGrid g;
  g.config = c;
  g.tile = tile;
  const Index n_types = static_cast<Index>(c.types.size());
  const Index tx = static_cast<Index>(std::lround(tile.length / tile.horizontal_scale));
  const Index ty = static_cast<Index>(std::lround(tile.width / tile.horizontal_scale));
  g.field = make_heightfield(tx * c.n_levels, ty * n_types, tile.horizontal_scale);
  for (Index level = 0; level < c.n_levels; ++level)
    for (Index col = 0; col < n_types; ++col) {
      const Terrain t = generate_terrain(c.types[static_cast<std::size_t>(col)],
                                         level_difficulty(level, c.n_levels), tile, rng);
      g.field.heights.block(level * tx, col * ty, tx, ty) = t.field.heights.topLeftCorner(tx, ty);
      g.features.push_back(t.features);
    }
  return g;
}

}  // namespace cmoe
