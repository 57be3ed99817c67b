// SPDX-License-Identifier: BSD-3-Clause
// Renders what the terrain generators and the height-noise models make, as PNG images:
//
//   terrain_gallery.png   the paper's 8 terrains (columns: slope, stairs up, stairs down, gap,
//                         hurdle, discrete, mix1, mix2) at difficulty 0, 0.5 and 1 (rows), each
//                         a 10 m x 10 m tile seen from above at 0.1 m per pixel, walking left to
//                         right; each tile black at its lowest point, white at its highest (a
//                         range of at least 0.3 m)
//   mixed_course.png      the paper's mixed course (hurdles, uphill, stairs down, gaps), 27 m x 3 m
//   elevation_maps.png    the 11 x 7 elevation map in front of a robot on four terrains at
//                         difficulty 1 (columns): clean (top row) and with the noise models (second
//                         row: uniform, salt and pepper, chamfered edges), x forward to the right
//
//     cmoe_terrain_gallery [output-directory]     (default: docs/images)
#include <cmoe/core.hpp>
#include <cmoe/terrain.hpp>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

using namespace cmoe;

int main(int argc, char** argv) {
  const std::string dir = argc > 1 ? argv[1] : "docs/images";
  Rng rng(2026);
  const double lo = -0.5, hi = 1.0;
  const Index tile_px = 100, gap = 4;

  // the gallery: 3 difficulties x 8 terrains
  const double difficulties[] = {0.0, 0.5, 1.0};
  GrayImage gallery = make_image(8 * (tile_px + gap) + gap, 3 * (tile_px + gap) + gap, 128);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 8; ++c) {
      TerrainTileConfig tile;
      const Terrain t = generate_terrain(kPaperTerrains[c], difficulties[r], tile, rng);
      const double tmin = t.field.heights.minCoeff(), tmax = t.field.heights.maxCoeff();
      const GrayImage img = heightfield_image(t.field, tmin, std::max(tmax, tmin + 0.3), 2);
      paste(gallery, img, gap + c * (tile_px + gap), gap + r * (tile_px + gap));
    }
  std::vector<std::pair<std::string, Status>> written;
  written.emplace_back(dir + "/terrain_gallery.png", write_png(gallery, dir + "/terrain_gallery.png"));

  // the mixed course
  const Heightfield course = make_course(paper_mixed_course(), rng);
  const GrayImage course_img = heightfield_image(course, -1.0, 1.5, 1);
  written.emplace_back(dir + "/mixed_course.png", write_png(course_img, dir + "/mixed_course.png"));

  // elevation maps, clean and noisy, in front of the first feature of four terrains
  const TerrainType map_types[] = {TerrainType::StairsUp, TerrainType::Gap, TerrainType::Hurdle,
                                   TerrainType::Mix2};
  const Index scale = 12, mw = 11 * scale, mh = 7 * scale;
  GrayImage maps = make_image(4 * (mw + gap) + gap, 2 * (mh + gap) + gap, 128);
  ElevationMapConfig mc;
  HeightNoiseConfig noise;
  noise.salt_pepper_probability = 0.03;
  noise.chamfer_radius_min = noise.chamfer_radius_max = 0.1;
  for (int k = 0; k < 4; ++k) {
    TerrainTileConfig tile;
    const Terrain t = generate_terrain(map_types[k], 1.0, tile, rng);
    MapPose pose;
    pose.x = t.features.feature_x.empty() ? 2.0 : t.features.feature_x.front() - 0.3;
    pose.y = tile.width / 2;
    Vector<float> clean(mc.size());
    sample_elevation_map(t.field, mc, pose, clean);
    const EpisodeMapNoise e = draw_episode_map_noise(noise, rng);
    pose.offset_x = e.offset_x;
    pose.offset_y = e.offset_y;
    pose.yaw_noise = e.yaw;
    Vector<float> noisy(mc.size());
    sample_elevation_map(t.field, mc, pose, noisy);
    chamfer_edges(noisy, mc.rows, mc.cols, draw_chamfer_radius(noise, mc.dx, rng), noise.chamfer_jump);
    apply_additive_noise(noisy, noise, 1.0, rng);
    apply_salt_pepper(noisy, mc.rows, mc.cols, noise, 1.0, rng);
    paste(maps, map_image(clean, mc.rows, mc.cols, lo, hi, scale), gap + k * (mw + gap), gap);
    paste(maps, map_image(noisy, mc.rows, mc.cols, lo, hi, scale), gap + k * (mw + gap), 2 * gap + mh);
  }
  written.emplace_back(dir + "/elevation_maps.png", write_png(maps, dir + "/elevation_maps.png"));

  int failed = 0;
  for (const auto& [path, status] : written) {
    if (status.ok()) {
      std::printf("wrote %s\n", path.c_str());
    } else {
      std::fprintf(stderr, "%s\n", status.error().message().c_str());
      ++failed;
    }
  }
  return failed == 0 ? 0 : 1;
}
