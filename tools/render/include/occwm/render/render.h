#pragma once
// Shaded voxel views of occupancy frames, written as PNG.
//
// A frame is drawn in its own grid's coordinates (x = i, y = j, z = k = height, metres from the
// grid's minimum corner) from a fixed oblique 3/4 view above the grid, with an orthographic
// projection and a z-buffer. Only occupied voxels (labels 1..11) are drawn; empty (0) and
// unknown (255) voxels are hidden. Each voxel face whose neighbour is not occupied and which
// faces the viewer is filled with the class colour of the paper's palette (kClassTable), shaded
// by a fixed directional light according to the face normal, with darker voxel outlines.
// Optionally the camera's viewing frustum (cam_to_world, mapped into the grid through
// grid_to_world) is drawn as lines: solid where visible, light where hidden by voxels.
#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "occwm/classes.h"
#include "occwm/grid.h"
#include "occwm/sequence.h"

namespace occwm::render {

using Rgb = std::array<std::uint8_t, 3>;

inline constexpr Rgb kBackground{255, 255, 255};

// An 8-bit RGB image, rows top to bottom, 3 bytes per pixel.
struct Image {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgb;

  Image() = default;
  Image(int w, int h, Rgb fill = kBackground);
  [[nodiscard]] Rgb pixel(int x, int y) const;
  void set(int x, int y, Rgb c);
};

struct RenderOptions {
  int size = 480;               // each frame is a size x size panel
  bool frustum = false;         // draw the camera frustum
  double frustum_depth = 1.5;   // metres along the optical axis
  bool legend = true;           // class legend in the first panel's top-left corner
  bool labels = true;           // "frame N" in each panel's bottom-left corner
  bool box = true;              // outline of the grid's bounding box
  bool outlines = true;         // darker voxel edges
  double azimuth_deg = -120.0;  // direction of the viewer around the height axis, from +x
  double elevation_deg = 40.0;  // angle of the viewer above the horizontal
  std::array<bool, kMaxClasses> hidden{};  // classes not drawn (e.g. ceiling, to look inside)
  int classes = kNumClasses;  // the legend's classes (render_frames: the sequence's table)
};

// Renders one frame into a size x size panel. Throws std::invalid_argument when the frame's
// label count does not match the grid or the size is outside 16..8192.
Image render_frame(const GridSpec& grid, const Frame& frame, const RenderOptions& opts = {});

// Renders seq.frames[p] for each p in positions, side by side (width = n * size, height = size).
// The legend, if enabled, is drawn in the first panel only. Throws std::out_of_range naming the
// sequence when a position is not a frame of it.
Image render_frames(const Sequence& seq, std::span<const std::size_t> positions,
                    const RenderOptions& opts = {}, const std::string& name = "<sequence>");

// Images stacked top to bottom, each under a title line (the widest sets the width).
struct TitledImage {
  std::string title;
  Image image;
};
Image stack_titled(std::span<const TitledImage> rows);

// PNG encoding (libpng, in memory) and atomic writing (temporary file + rename).
std::vector<std::uint8_t> encode_png(const Image& img);
void write_png(const std::filesystem::path& path, const Image& img);

// Draws text with the built-in 5x7 font (lower-case letters, digits, a few symbols; upper-case
// is drawn as lower-case, other characters as blanks). Each glyph cell is 6*scale wide.
void draw_text(Image& img, int x, int y, std::string_view text, Rgb colour, int scale = 1);

}  // namespace occwm::render
