#pragma once
// Whole-file reads and atomic writes (temporary file in the same directory + rename).
#include <cstdint>
#include <filesystem>
#include <span>
#include <string_view>
#include <vector>

namespace occwm {

std::vector<std::uint8_t> read_file_bytes(const std::filesystem::path& path);
void write_file_atomic(const std::filesystem::path& path, std::span<const std::uint8_t> bytes);
void write_file_atomic(const std::filesystem::path& path, std::string_view text);

}  // namespace occwm
