#pragma once
// Errors raised on load paths (file parsing, validation). Step paths never throw.
#include <stdexcept>
#include <string>

namespace occwm {

// A file or buffer was refused: truncated, corrupt, wrong identifier, unsupported version or
// semantically invalid. what() names the problem (and the file, where one is known).
class FormatError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// An operating-system level I/O failure (open, read, write, rename).
class IoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace occwm
