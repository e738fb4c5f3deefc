// PNG encoding with libpng's simplified API (no setjmp/longjmp error handling needed).
#include <png.h>

#include <cstring>
#include <stdexcept>
#include <string>

#include "occwm/error.h"
#include "occwm/file_io.h"
#include "occwm/render/render.h"

namespace occwm::render {

std::vector<std::uint8_t> encode_png(const Image& img) {
  if (img.width <= 0 || img.height <= 0 ||
      img.rgb.size() !=
          static_cast<std::size_t>(img.width) * static_cast<std::size_t>(img.height) * 3) {
    throw std::invalid_argument("png: image is empty or its pixel buffer has the wrong size");
  }
  png_image image;
  std::memset(&image, 0, sizeof image);
  image.version = PNG_IMAGE_VERSION;
  image.width = static_cast<png_uint_32>(img.width);
  image.height = static_cast<png_uint_32>(img.height);
  image.format = PNG_FORMAT_RGB;
  png_alloc_size_t size = 0;
  const png_int_32 stride = img.width * 3;
  if (png_image_write_to_memory(&image, nullptr, &size, 0, img.rgb.data(), stride, nullptr) == 0) {
    const std::string msg = image.message;
    png_image_free(&image);
    throw std::runtime_error("png: encoding failed: " + msg);
  }
  std::vector<std::uint8_t> out(size);
  if (png_image_write_to_memory(&image, out.data(), &size, 0, img.rgb.data(), stride, nullptr) ==
      0) {
    const std::string msg = image.message;
    png_image_free(&image);
    throw std::runtime_error("png: encoding failed: " + msg);
  }
  out.resize(size);
  return out;
}

void write_png(const std::filesystem::path& path, const Image& img) {
  const auto bytes = encode_png(img);
  write_file_atomic(path, bytes);
}

}  // namespace occwm::render
