#include <gtest/gtest.h>
#include <png.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <set>

#include "occwm/classes.h"
#include "occwm/file_io.h"
#include "occwm/render/render.h"
#include "test_eval_helpers.h"

namespace occwm {
namespace {

using render::Image;
using render::RenderOptions;

// Decodes a PNG with libpng's simplified API; returns width, height and RGB pixels.
Image decode_png(const std::vector<std::uint8_t>& bytes) {
  png_image image;
  std::memset(&image, 0, sizeof image);
  image.version = PNG_IMAGE_VERSION;
  EXPECT_NE(png_image_begin_read_from_memory(&image, bytes.data(), bytes.size()), 0);
  image.format = PNG_FORMAT_RGB;
  Image out(static_cast<int>(image.width), static_cast<int>(image.height));
  EXPECT_NE(png_image_finish_read(&image, nullptr, out.rgb.data(), 0, nullptr), 0);
  return out;
}

std::set<render::Rgb> colours(const Image& img) {
  std::set<render::Rgb> s;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) s.insert(img.pixel(x, y));
  return s;
}

TEST(Render, FrameRowHasRightSizeAndPaletteColours) {
  const Sequence seq = testing::make_room_sequence(3);
  const std::vector<std::size_t> frames{0, 2};
  RenderOptions opts;
  opts.size = 200;
  opts.frustum = true;
  const Image img = render::render_frames(seq, frames, opts);
  EXPECT_EQ(img.width, 400);
  EXPECT_EQ(img.height, 200);
  // The legend shows every class colour exactly; the scene shows shaded class colours. The top
  // faces are lit almost fully: the floor (the most common class) must appear near its colour.
  const auto cs = colours(img);
  for (int c = 1; c < kNumClasses; ++c) {
    EXPECT_TRUE(cs.count(kClassTable[static_cast<std::size_t>(c)].rgb)) << "class " << c;
  }
  RenderOptions bare = opts;
  bare.legend = false;
  bare.labels = false;
  bare.box = false;
  bare.frustum = false;
  bare.outlines = false;
  const Image scene = render::render_frame(seq.grid, seq.frames[0], bare);
  std::size_t floorish = 0;
  const auto fl = kClassTable[to_u8(Label::Floor)].rgb;
  for (int y = 0; y < scene.height; ++y) {
    for (int x = 0; x < scene.width; ++x) {
      const auto p = scene.pixel(x, y);
      // Same hue as the floor colour: channel ratios match (a shaded copy of it).
      const double f = static_cast<double>(p[1]) / fl[1];
      if (p != render::kBackground && std::abs(p[0] - fl[0] * f) < 3 &&
          std::abs(p[2] - fl[2] * f) < 3)
        ++floorish;
    }
  }
  EXPECT_GT(floorish, 1000u);

  // PNG round trip.
  const auto png = render::encode_png(img);
  ASSERT_GT(png.size(), 8u);
  EXPECT_EQ(png[1], 'P');
  const Image back = decode_png(png);
  EXPECT_EQ(back.width, img.width);
  EXPECT_EQ(back.height, img.height);
  EXPECT_EQ(back.rgb, img.rgb);
}

TEST(Render, NothingDrawnForEmptyOrUnknownFrame) {
  Sequence seq = testing::make_room_sequence(1);
  RenderOptions opts;
  opts.size = 128;
  opts.legend = false;
  opts.labels = false;
  opts.box = false;
  for (const std::uint8_t fill : {kEmpty, kUnknown}) {
    Frame f = seq.frames[0];
    std::fill(f.labels.begin(), f.labels.end(), fill);
    const Image img = render::render_frame(seq.grid, f, opts);
    ASSERT_EQ(img.width, 128);
    EXPECT_EQ(colours(img), (std::set<render::Rgb>{render::kBackground})) << int(fill);
    // With the default decorations on, still no class colour appears in the scene.
    RenderOptions deco;
    deco.size = 128;
    deco.legend = false;
    const auto cs = colours(render::render_frame(seq.grid, f, deco));
    for (int c = 1; c < kNumClasses; ++c) {
      EXPECT_FALSE(cs.count(kClassTable[static_cast<std::size_t>(c)].rgb));
    }
  }
}

TEST(Render, SingleVoxelShowsThreeShadedFaces) {
  GridSpec g;
  g.dims = {4, 4, 4};
  Frame f;
  f.labels.assign(g.voxel_count(), kEmpty);
  f.labels[g.index(1, 1, 1)] = to_u8(Label::Bed);
  RenderOptions opts;
  opts.size = 120;
  opts.legend = opts.labels = opts.box = opts.outlines = false;
  const auto cs = colours(render::render_frame(g, f, opts));
  // Background + the top and two side faces, each a different shade.
  EXPECT_EQ(cs.size(), 4u);
}

TEST(Render, OutOfRangeFrameNamesSequence) {
  const Sequence seq = testing::make_room_sequence(2);
  const std::vector<std::size_t> frames{5};
  try {
    render::render_frames(seq, frames, {}, "some.occseq");
    FAIL() << "expected an exception";
  } catch (const std::out_of_range& e) {
    EXPECT_NE(std::string(e.what()).find("some.occseq"), std::string::npos);
  }
}

TEST(Render, FastEnough) {
  const Sequence seq = testing::make_room_sequence(1);
  const auto t0 = std::chrono::steady_clock::now();
  RenderOptions opts;
  opts.frustum = true;
  const auto png = render::encode_png(render::render_frame(seq.grid, seq.frames[0], opts));
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(s, 1.0);
  EXPECT_GT(png.size(), 1000u);
}

}  // namespace
}  // namespace occwm
