// Composing rendered panels into one picture.
#include <algorithm>

#include "occwm/render/render.h"

namespace occwm::render {

Image stack_titled(std::span<const TitledImage> rows) {
  constexpr int kTitle = 16;
  int width = 0, height = 0;
  for (const auto& r : rows) {
    width = std::max(width, r.image.width);
    height += kTitle + r.image.height;
  }
  Image img(width, height);
  int y0 = 0;
  for (const auto& r : rows) {
    draw_text(img, 4, y0 + 4, r.title, {0, 0, 0}, 1);
    y0 += kTitle;
    for (int y = 0; y < r.image.height; ++y)
      for (int x = 0; x < r.image.width; ++x) img.set(x, y0 + y, r.image.pixel(x, y));
    y0 += r.image.height;
  }
  return img;
}

}  // namespace occwm::render
