// The aligned world model's block (variant roboocc-aligned, format 1.3): its grid and classes
// (the model has no tokenizer), the input embedding of the warped history, the voxel head; both
// described in occwm/block_description.h.
#include <string>

#include "format/model_file/description_reader.h"
#include "format/model_file/internal.h"

namespace occwm::detail {

TokenizerGraph read_aligned_grid(GraphReader& r, const fbm::AlignedHead* p) {
  desc::Reader<fbm::AlignedHead> v(r, r.need(p, "aligned"), "aligned");
  TokenizerGraph g;
  describe_aligned_grid(v, g);
  return g;
}

AlignedGraph read_aligned_head(GraphReader& r, const fbm::AlignedHead* p,
                               const TokenizerGraph& grid, int dim) {
  return desc::read_block<AlignedGraph>(r, p, "aligned", grid, dim);
}

}  // namespace occwm::detail
