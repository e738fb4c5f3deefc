// TensorPool: strict consumption of the export's tensors.
#include "tensor_pool.h"

#include <cstring>

#include "occwm/error.h"

namespace occwm::convert {
namespace {

std::int64_t numel(const Shape& s) {
  std::int64_t n = 1;
  for (auto d : s) n *= d;
  return n;
}

}  // namespace

std::span<const std::uint8_t> OutTensor::bytes() const {
  if (owned.empty()) return data;
  return {reinterpret_cast<const std::uint8_t*>(owned.data()), owned.size() * sizeof(float)};
}

std::string shape_text(const Shape& s) {
  std::string t = "[";
  for (std::size_t i = 0; i < s.size(); ++i) t += (i ? ", " : "") + std::to_string(s[i]);
  return t + "]";
}

void TensorPool::add_part(const std::string& part, const SafetensorsFile& file) {
  for (const auto& [name, t] : file.tensors) inputs_[part + "." + name] = Input{&file, &t, false};
}

const TensorPool::Input* TensorPool::take(const std::string& part, const std::string& name,
                                          const Shape& shape) {
  const std::string q = part + "." + name;
  const auto it = inputs_.find(q);
  if (it == inputs_.end()) {
    problems_.push_back("missing " + q + " " + shape_text(shape));
    return nullptr;
  }
  Input& in = it->second;
  if (in.consumed) {
    problems_.push_back("used twice " + q);
    return nullptr;
  }
  in.consumed = true;
  if (in.tensor->dtype != "F32") {
    problems_.push_back("wrong dtype " + q + " is " + in.tensor->dtype + ", expected F32");
    return nullptr;
  }
  if (in.tensor->shape != shape) {
    problems_.push_back("wrong shape " + q + " is " + shape_text(in.tensor->shape) + ", expected " +
                        shape_text(shape));
    return nullptr;
  }
  return &in;
}

int TensorPool::copy(const std::string& part, const std::string& name, const Shape& shape,
                     const Shape& stored) {
  const Input* in = take(part, name, shape);
  if (in == nullptr) return -1;
  OutTensor t;
  t.name = part + "." + name;
  t.shape = stored.empty() ? shape : stored;
  if (numel(t.shape) != numel(shape)) throw FormatError("internal: reshape of " + t.name);
  t.data = in->file->data(*in->tensor);
  out_.push_back(std::move(t));
  return static_cast<int>(out_.size() - 1);
}

std::vector<float> TensorPool::consume(const std::string& part, const std::string& name,
                                       const Shape& shape) {
  const Input* in = take(part, name, shape);
  if (in == nullptr) return {};
  const auto bytes = in->file->data(*in->tensor);
  std::vector<float> v(bytes.size() / sizeof(float));
  if (!bytes.empty()) std::memcpy(v.data(), bytes.data(), bytes.size());
  return v;
}

int TensorPool::add_derived(const std::string& part, const std::string& name, const Shape& shape,
                            std::vector<float> values, std::vector<std::string> sources) {
  if (static_cast<std::int64_t>(values.size()) != numel(shape)) {
    throw FormatError("internal: " + part + "." + name + " has the wrong number of values");
  }
  OutTensor t;
  t.name = part + "." + name;
  t.shape = shape;
  t.owned = std::move(values);
  t.sources = std::move(sources);
  out_.push_back(std::move(t));
  return static_cast<int>(out_.size() - 1);
}

std::vector<float> TensorPool::values(int index) const {
  if (index < 0) return {};
  const auto bytes = out_[static_cast<std::size_t>(index)].bytes();
  std::vector<float> v(bytes.size() / sizeof(float));
  if (!bytes.empty()) std::memcpy(v.data(), bytes.data(), bytes.size());
  return v;
}

void TensorPool::finish() const {
  std::vector<std::string> all = problems_;
  for (const auto& [q, in] : inputs_) {
    if (!in.consumed) all.push_back("not consumed " + q);
  }
  if (all.empty()) return;
  std::string msg =
      "the export does not match the graph (" + std::to_string(all.size()) + " problems): ";
  for (std::size_t i = 0; i < all.size(); ++i) msg += (i ? "; " : "") + all[i];
  throw FormatError(msg);
}

}  // namespace occwm::convert
