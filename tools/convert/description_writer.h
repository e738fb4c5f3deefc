#pragma once
// desc::Writer: walks a block's description (occwm/block_description.h) over the in-memory block
// and writes its table, taking its tensors from the export (the TensorPool) by name. The
// description's checks run here too: what the loader would refuse is refused at conversion.
//
// FlatBuffers wants a table's children (tables, vectors) finished before the table starts, so
// the writer records each field's add while the description runs (children are written then, in
// the description's order) and starts the table at the end. Fields are added as flatc's Create*
// functions add them (by size, then last field first), so a described block is byte for byte
// the file the hand-written Create* call gave.
#include <algorithm>
#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "block_builder.h"
#include "occwm/block_description.h"
#include "occwm/error.h"

namespace occwm::desc {

// What a builder's add method takes: `void (Builder::*)(T)` -> T.
template <typename Adder>
struct AddArg;
template <typename B, typename T>
struct AddArg<void (B::*)(T)> {
  using builder = B;
  using type = T;
};

struct WriteContext {
  flatbuffers::FlatBufferBuilder& fb;
  convert::TensorPool& pool;
  std::string part;  // "world_model", "tokenizer"
  // Tensors the converter computes or reshapes instead of copying (its rewrites), by export
  // name: called when the description reaches the tensor, so the file's tensor order is the
  // description's. Returns the output index (-1 after a problem the pool records).
  std::map<std::string, std::function<int()>> rewrites;
};

template <typename Table>
class Writer {
 public:
  using TableBuilder = typename Table::Builder;

  Writer(WriteContext& c, std::string export_prefix, std::string where)
      : c_(c), export_(std::move(export_prefix)), where_(std::move(where)) {}

  template <auto G, auto A>
  void integer(Field<G, A> f, int& x, std::int64_t lo, std::int64_t hi) {
    check(x >= lo && x <= hi, std::string(f.name) + " = " + std::to_string(x) + " is outside " +
                                  std::to_string(lo) + ".." + std::to_string(hi));
    add<A>(x);
  }
  template <auto G, auto A>
  void width(Field<G, A> f, int& x, int expected, const char* /*why*/) {
    if (expected >= 0) x = expected;
    integer(f, x, 1, kMaxChannels);
  }
  template <auto G, auto A>
  void expect(Field<G, A> f, int x, int expected, const char* why) {
    check(expected < 0 || x == expected, std::string(f.name) + " = " + std::to_string(x) +
                                             ", expected " + std::to_string(expected) + " (" + why +
                                             ")");
  }
  template <auto G, auto A>
  void real(Field<G, A>, float& x) {
    add<A>(x);
  }
  template <auto G, auto A>
  void eps(Field<G, A> f, float& x) {
    check(x > 0.0f && x < 1.0f,
          std::string(f.name) + " = " + std::to_string(x) + " is not a small positive number");
    add<A>(x);
  }
  template <auto G, auto A>
  void flag(Field<G, A>, bool& x) {
    add<A>(x);
  }
  template <auto G, auto A, std::size_t N>
  void ints(Field<G, A> f, std::array<int, N>& x, std::int64_t lo, std::int64_t hi) {
    for (int v : x)
      check(v >= lo && v <= hi, std::string(f.name) + " value " + std::to_string(v) +
                                    " is outside " + std::to_string(lo) + ".." +
                                    std::to_string(hi));
    // A vector of scalars is written just before its table (as the hand-written builders did).
    const std::vector<int> values(x.begin(), x.end());
    const std::size_t slot = vectors_.size();
    vectors_.push_back(0);
    deferred_.push_back([this, values, slot] { vectors_[slot] = c_.fb.CreateVector(values).o; });
    record<A>([this, slot](TableBuilder& b) {
      (b.*A)(flatbuffers::Offset<flatbuffers::Vector<std::int32_t>>(vectors_[slot]));
    });
  }
  template <auto G, auto A>
  void tensor(Field<G, A>, TensorView&, const std::vector<std::int64_t>& shape, const char* name) {
    add<A>(take(join(export_, name), shape));
  }
  template <auto G, auto A>
  void values(Field<G, A>, std::vector<float>&, const std::vector<std::int64_t>& shape,
              const char* name) {
    add<A>(take(join(export_, name), shape));
  }
  template <auto G, auto A>
  void scalar(Field<G, A>, float&, const char* name) {
    add<A>(take(join(export_, name), {1}));
  }
  template <auto G, auto A>
  bool no_tensor(Field<G, A>) {
    return true;  // an absent tensor is the field's default (-1): nothing to write
  }
  template <auto G, auto A>
  bool present(Field<G, A>, bool& x) {
    return x;
  }
  template <auto G, auto A, typename Block, typename... Ctx>
  void child(Field<G, A> f, Block& x, const std::string& name, Ctx&&... ctx) {
    using Child = ChildTable<G>;
    Writer<Child> w(c_, join(export_, name), where_ + "." + f.path);
    describe(w, x, std::forward<Ctx>(ctx)...);
    add<A>(w.finish());
  }
  template <auto G, auto A, typename Block, typename Fn>
  void children(Field<G, A> f, std::vector<Block>& xs, std::int64_t lo, std::int64_t hi, Fn&& fn) {
    const auto n = static_cast<std::int64_t>(xs.size());
    check(n >= lo && n <= hi, std::string(f.name) + " = " + std::to_string(n) + " is outside " +
                                  std::to_string(lo) + ".." + std::to_string(hi));
    if (xs.empty()) return;  // absent == empty
    using Elem = VectorElement<ChildTable<G>>;
    std::vector<flatbuffers::Offset<Elem>> out;
    for (std::size_t i = 0; i < xs.size(); ++i) {
      Writer<Elem> w(c_, export_, where_ + "." + f.name + "." + std::to_string(i));
      fn(w, xs[i], static_cast<int>(i));
      out.push_back(w.finish());
    }
    add<A>(c_.fb.CreateVector(out));
  }
  void check(bool ok, const std::string& what) const {
    if (!ok) throw FormatError(where_ + ": " + what);
  }

  // Writes the table: the deferred scalar vectors, then every recorded field.
  flatbuffers::Offset<Table> finish() {
    for (auto& d : deferred_) d();
    // flatc's Create*: fields by size, largest first; among equals the last declared first.
    std::stable_sort(adds_.begin(), adds_.end(), [](const Add& a, const Add& b) {
      return a.size != b.size ? a.size > b.size : a.order > b.order;
    });
    TableBuilder b(c_.fb);
    for (auto& a : adds_) a.apply(b);
    return b.Finish();
  }

 private:
  int take(const std::string& name, const std::vector<std::int64_t>& shape) {
    const auto it = c_.rewrites.find(name);
    return it != c_.rewrites.end() ? it->second() : c_.pool.copy(c_.part, name, shape);
  }

  struct Add {
    std::size_t size = 0;
    int order = 0;
    std::function<void(TableBuilder&)> apply;
  };

  template <auto A>
  void record(std::function<void(TableBuilder&)> fn) {
    using T = typename AddArg<decltype(A)>::type;
    adds_.push_back({sizeof(T), static_cast<int>(adds_.size()), std::move(fn)});
  }
  template <auto A, typename Value>
  void add(Value value) {
    using T = typename AddArg<decltype(A)>::type;
    record<A>([value](TableBuilder& b) { (b.*A)(static_cast<T>(value)); });
  }

  WriteContext& c_;
  std::string export_, where_;
  std::vector<Add> adds_;
  std::vector<std::function<void()>> deferred_;
  std::vector<flatbuffers::uoffset_t> vectors_;
};

// Writes `o` as a `Table` whose tensors are `export_prefix`.* of the context's part.
template <typename Table, typename Block, typename... Ctx>
flatbuffers::Offset<Table> write_block(WriteContext& c, const std::string& export_prefix,
                                       const std::string& where, Block& o, Ctx&&... ctx) {
  Writer<Table> w(c, export_prefix, where);
  describe(w, o, std::forward<Ctx>(ctx)...);
  return w.finish();
}

}  // namespace occwm::desc

namespace occwm::convert {

template <typename Table, typename Block, typename... Ctx>
Offset<Table> BlockBuilder::write(const std::string& export_prefix, Block& o, Ctx&&... ctx) {
  desc::WriteContext c{fb_, pool_, part_, {}};
  return desc::write_block<Table>(c, export_prefix, desc::join(part_, export_prefix), o,
                                  std::forward<Ctx>(ctx)...);
}

}  // namespace occwm::convert
