#pragma once
// The semantic class table of RoboOccWorld / Occ-ScanNet and the paper's palette.
#include <array>
#include <cstdint>
#include <string_view>

#include "occwm/limits.h"  // kMaxClasses

namespace occwm {

inline constexpr std::uint8_t kEmpty = 0;
inline constexpr std::uint8_t kUnknown = 255;
// The standard table: 0 empty + 11 semantic classes. A data set's own table (Sequence::classes,
// a model's class table) may extend it: the `people` track appends `person` (12). Label values
// run 0..classes-1 of the table in use, at most kMaxClasses.
inline constexpr int kNumClasses = 12;
inline constexpr int kNumSemantic = 11;  // classes 1..11 of the standard table
inline constexpr std::uint8_t kPerson = 12;

enum class Label : std::uint8_t {
  Empty = 0,
  Ceiling = 1,
  Floor = 2,
  Wall = 3,
  Window = 4,
  Chair = 5,
  Bed = 6,
  Sofa = 7,
  Table = 8,
  Tvs = 9,
  Furniture = 10,
  Objects = 11,
};

struct ClassEntry {
  std::uint8_t id;
  std::string_view name;
  std::array<std::uint8_t, 3> rgb;
};

// Index = label id. Colours from the paper's figure palette; empty has no colour of its own.
inline constexpr std::array<ClassEntry, kNumClasses> kClassTable{{
    {0, "empty", {255, 255, 255}},
    {1, "ceiling", {214, 8, 40}},
    {2, "floor", {43, 160, 4}},
    {3, "wall", {158, 216, 229}},
    {4, "window", {114, 158, 206}},
    {5, "chair", {204, 204, 91}},
    {6, "bed", {255, 186, 119}},
    {7, "sofa", {147, 102, 188}},
    {8, "table", {30, 119, 181}},
    {9, "tvs", {160, 188, 33}},
    {10, "furniture", {255, 127, 12}},
    {11, "objects", {196, 175, 214}},
}};

// The person class appended by the people track (id kPerson).
inline constexpr ClassEntry kPersonClass{kPerson, "person", {255, 30, 150}};

constexpr bool is_valid_label(std::uint8_t v) { return v < kNumClasses || v == kUnknown; }
// Valid for a table of `classes` classes (labels 0..classes-1) or unknown.
constexpr bool is_valid_label(std::uint8_t v, int classes) {
  return static_cast<int>(v) < classes || v == kUnknown;
}

// Name and colour of class c: the standard table, person, or "class N" (grey) beyond them.
inline ClassEntry class_entry(int c) {
  if (c >= 0 && c < kNumClasses) return kClassTable[static_cast<std::size_t>(c)];
  if (c == kPerson) return kPersonClass;
  return {static_cast<std::uint8_t>(c), "class", {128, 128, 128}};
}

constexpr std::uint8_t to_u8(Label l) { return static_cast<std::uint8_t>(l); }

}  // namespace occwm
