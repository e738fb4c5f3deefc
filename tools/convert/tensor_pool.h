#pragma once
// The export's tensors on their way into the model file. Block builders ask for each tensor by
// name and expected shape; the pool hands out output tensor indices, remembers every problem
// (missing, wrong shape or dtype) instead of stopping at the first, and at the end refuses the
// export if there were problems or if any input tensor was never consumed.
#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "occwm/convert/safetensors.h"

namespace occwm::convert {

using Shape = std::vector<std::int64_t>;

// A tensor of the model file: copied bytes of an export tensor, or values computed here.
struct OutTensor {
  std::string name;  // qualified: "<part>.<exported name>"
  Shape shape;
  std::span<const std::uint8_t> data;  // copied: into the export file's bytes
  std::vector<float> owned;            // computed: the values

  std::vector<std::string> sources;  // qualified names it was computed from (empty: copied)

  std::span<const std::uint8_t> bytes() const;  // what the file stores
};

class TensorPool {
 public:
  // Registers the tensors of one part ("tokenizer", "world_model"); `file` must outlive the pool.
  void add_part(const std::string& part, const SafetensorsFile& file);

  // Copies an export tensor into the file; `stored` replaces its shape (same element count,
  // e.g. a 1x1x1 conv stored as a linear). Returns the output index, -1 after a problem.
  int copy(const std::string& part, const std::string& name, const Shape& shape,
           const Shape& stored = {});
  // The float values of an export tensor a rewrite consumes (empty after a problem).
  std::vector<float> consume(const std::string& part, const std::string& name, const Shape& shape);
  // Adds a computed tensor (`values.size()` must match `shape`).
  int add_derived(const std::string& part, const std::string& name, const Shape& shape,
                  std::vector<float> values, std::vector<std::string> sources);

  // The float values of output tensor `index` (empty for -1).
  std::vector<float> values(int index) const;

  // Throws FormatError listing every missing, mis-shaped and unconsumed tensor.
  void finish() const;
  bool ok() const { return problems_.empty(); }

  std::vector<OutTensor>& outputs() { return out_; }

 private:
  struct Input {
    const SafetensorsFile* file = nullptr;
    const SafeTensor* tensor = nullptr;
    bool consumed = false;
  };
  const Input* take(const std::string& part, const std::string& name, const Shape& shape);

  std::map<std::string, Input> inputs_;  // by qualified name
  std::vector<std::string> problems_;
  std::vector<OutTensor> out_;
};

std::string shape_text(const Shape& s);

}  // namespace occwm::convert
