#include "engine/tokenizer_exec.h"

namespace occwm::engine {

void run_encoder(const TokenizerP& t, const TokBufs& b, const std::uint8_t* labels,
                 std::int32_t* tokens, const Exec& e, BlockTrace* trace) noexcept {
  // The activation buffers are shared with the other stages: re-zero the padding first.
  kernels::team_serial([&] {
    for (const FeatureMap* m : {&b.fx, &b.fh, &b.hx, &b.hh}) kernels::clear_border(*m);
  });
  kernels::label_conv(t.enc_in, labels, b.runs, b.counts, b.fx, e);
  trace_map(trace, "encoder.conv_in", false, 0, b.fx);
  for (const ResBlockP& blk : t.enc_full) {
    res_block(blk, b.fx, b.fh, b.ft, b.gn, e);
    trace_map(trace, blk.name.c_str(), false, 0, b.fx);
  }
  conv2d(t.enc_down, b.fx, b.hx, nullptr, Act::kNone, e);
  trace_map(trace, "encoder.down", false, 0, b.hx);
  for (const ResBlockP& blk : t.enc_half) {
    res_block(blk, b.hx, b.hh, b.ht, b.gn, e);
    trace_map(trace, blk.name.c_str(), false, 0, b.hx);
  }
  group_norm(t.enc_norm, b.hx, b.hh, true, b.gn, e);
  const FeatureMap ze{b.ze, t.hx, t.hy, 0, t.code_dim, t.code_dim};
  conv2d(t.enc_out, b.hh, ze, nullptr, Act::kNone, e);
  trace_map(trace, "encoder", false, 0, ze);
  const int cells = t.hx * t.hy;
  const kernels::PackedMatrix dist = t.code_dist.view();
  kernels::linear(dist, cells, b.ze, t.code_dim, b.dist, t.codes, Act::kNone, e);
  kernels::argmin_rows(cells, t.codes, b.dist, tokens, e);
}

void run_decoder(const TokenizerP& t, const TokBufs& b, const std::int32_t* tokens,
                 std::uint8_t* labels, float* probs, float* logits, const Exec& e,
                 BlockTrace* trace) noexcept {
  kernels::team_serial([&] {
    for (const FeatureMap* m : {&b.zq, &b.dhx, &b.dhh, &b.dfx, &b.dfh}) kernels::clear_border(*m);
  });
  kernels::embed_tokens(tokens, t.codebook, b.zq, e);
  conv2d(t.dec_in, b.zq, b.dhx, nullptr, Act::kNone, e);
  trace_map(trace, "decoder.conv_in", false, 0, b.dhx);
  for (const ResBlockP& blk : t.dec_half) {
    res_block(blk, b.dhx, b.dhh, b.dht, b.gn, e);
    trace_map(trace, blk.name.c_str(), false, 0, b.dhx);
  }
  kernels::upsample_conv(t.dec_up.w, b.dhx, b.dfx, Act::kNone, e);
  trace_map(trace, "decoder.up", false, 0, b.dfx);
  for (const ResBlockP& blk : t.dec_full) {
    res_block(blk, b.dfx, b.dfh, b.dft, b.gn, e);
    trace_map(trace, blk.name.c_str(), false, 0, b.dfx);
  }
  group_norm(t.dec_norm, b.dfx, b.dfh, true, b.gn, e);
  const int width = t.gz * t.voxel_dim;
  const FeatureMap out{b.out, t.gx, t.gy, 0, width, width};
  conv2d(t.dec_out, b.dfh, out, nullptr, Act::kNone, e);
  trace_map(trace, "decoder.conv_out", false, 0, out);
  kernels::classify_voxels(t.gx * t.gy, t.gz, t.voxel_dim, t.classes, b.out, width, t.cls_w,
                           t.cls_b, labels, probs, logits, e);
}

}  // namespace occwm::engine
