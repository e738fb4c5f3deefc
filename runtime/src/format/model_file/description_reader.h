#pragma once
// desc::Reader: walks a block's description (occwm/block_description.h) over one table of a
// verified model file and fills the in-memory block, every field checked by the GraphReader,
// every message prefixed with the block's path in the file ("aligned.fusion_in").
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "format/model_file/internal.h"
#include "occwm/block_description.h"

namespace occwm::desc {

template <typename Table>
class Reader {
 public:
  Reader(detail::GraphReader& r, const Table& t, std::string where)
      : r_(r), t_(t), where_(std::move(where)) {}

  template <auto G, auto A>
  void integer(Field<G, A> f, int& x, std::int64_t lo, std::int64_t hi) {
    x = r_.in_range(where_, f.name, (t_.*G)(), lo, hi);
  }
  template <auto G, auto A>
  void width(Field<G, A> f, int& x, int expected, const char* why) {
    x = r_.in_range(where_, f.name, (t_.*G)(), 1, kMaxChannels);
    r_.expect(where_, f.name, x, expected, why);
  }
  template <auto G, auto A>
  void expect(Field<G, A> f, int x, int expected, const char* why) {
    r_.expect(where_, f.name, x, expected, why);
  }
  template <auto G, auto A>
  void real(Field<G, A>, float& x) {
    x = (t_.*G)();
  }
  template <auto G, auto A>
  void eps(Field<G, A> f, float& x) {
    x = r_.eps(where_, f.name, (t_.*G)());
  }
  template <auto G, auto A>
  void flag(Field<G, A>, bool& x) {
    x = (t_.*G)();
  }
  template <auto G, auto A, std::size_t N>
  void ints(Field<G, A> f, std::array<int, N>& x, std::int64_t lo, std::int64_t hi) {
    const auto* v = (t_.*G)();
    if (v == nullptr || v->size() != N)
      r_.fail(where_, std::string(f.name) + " must have " + std::to_string(N) + " values");
    for (flatbuffers::uoffset_t i = 0; i < N; ++i)
      x[i] = r_.in_range(where_, f.name, v->Get(i), lo, hi);
  }
  template <auto G, auto A>
  void tensor(Field<G, A> f, TensorView& x, const std::vector<std::int64_t>& shape,
              const char* /*export*/) {
    x = r_.tensor(where_, f.name, (t_.*G)(), shape);
  }
  template <auto G, auto A>
  void scalar(Field<G, A> f, float& x, const char* /*export*/) {
    x = r_.tensor(where_, f.name, (t_.*G)(), {1}).data[0];
    if (!std::isfinite(x)) r_.fail(where_, std::string(f.name) + " is not finite");
  }
  template <auto G, auto A>
  void values(Field<G, A> f, std::vector<float>& x, const std::vector<std::int64_t>& shape,
              const char* /*export*/) {
    const TensorView t = r_.tensor(where_, f.name, (t_.*G)(), shape);
    x.assign(t.data, t.data + t.numel());
  }
  template <auto G, auto A>
  bool no_tensor(Field<G, A>) {
    return (t_.*G)() < 0;
  }
  template <auto G, auto A>
  bool present(Field<G, A>, bool& x) {
    x = (t_.*G)() != nullptr;
    return x;
  }
  template <auto G, auto A, typename Block, typename... Ctx>
  void child(Field<G, A> f, Block& x, const std::string& /*export*/, Ctx&&... ctx) {
    const std::string where = where_ + "." + f.path;
    Reader<ChildTable<G>> v(r_, r_.need((t_.*G)(), where), where);
    describe(v, x, std::forward<Ctx>(ctx)...);
  }
  template <auto G, auto A, typename Block, typename Fn>
  void children(Field<G, A> f, std::vector<Block>& xs, std::int64_t lo, std::int64_t hi, Fn&& fn) {
    const auto* vec = (t_.*G)();
    const int n = vec == nullptr ? 0 : static_cast<int>(vec->size());
    r_.in_range(where_, f.name, n, lo, hi);
    using Elem = VectorElement<ChildTable<G>>;
    xs.clear();
    for (int i = 0; i < n; ++i) {
      const std::string where = where_ + "." + f.name + "." + std::to_string(i);
      Reader<Elem> v(r_, r_.need(vec->Get(static_cast<flatbuffers::uoffset_t>(i)), where), where);
      xs.emplace_back();
      fn(v, xs.back(), i);
    }
  }
  void check(bool ok, const std::string& what) const {
    if (!ok) r_.fail(where_, what);
  }

 private:
  detail::GraphReader& r_;
  const Table& t_;
  std::string where_;
};

// The block `Block` read from table `t` at path `where`, described by describe(v, o, ctx...).
template <typename Block, typename Table, typename... Ctx>
Block read_block(detail::GraphReader& r, const Table* t, const std::string& where, Ctx&&... ctx) {
  Reader<Table> v(r, r.need(t, where), where);
  Block o;
  describe(v, o, std::forward<Ctx>(ctx)...);
  return o;
}

}  // namespace occwm::desc
