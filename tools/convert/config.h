#pragma once
// The hyperparameters of model.json's "config" (occwm/model/config.py), read with type checks.
#include <array>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace occwm::convert {

struct TokenizerConfig {
  std::array<int, 3> grid{};
  int num_classes = 0, unknown_label = 0, class_embed_dim = 0, decoder_voxel_dim = 0;
  std::array<int, 2> channels{};
  int num_res_blocks = 0, num_groups = 0, codebook_size = 0, code_dim = 0;
};

struct WorldConfig {
  std::string variant;
  int codebook_size = 0, code_dim = 0, dim = 0, enc_layers = 0, mid_blocks = 0, dec_layers = 0;
  int num_heads = 0, ffn_dim = 0, pose_dim = 0, pose_hidden = 0, attn_window = 0, mid_groups = 0;
  std::string pose_encoding, temporal_bias;
  std::array<int, 3> long_kernel{};
  std::array<std::array<int, 3>, 2> short_kernels{};
  double norm_eps = 0;
  bool uses_hsta = false, uses_ccsa = false;
};

// The roboocc-geo head (occwm/model/config.py GeoHeadConfig).
struct GeoConfig {
  int embed_dim = 0, hidden = 0, kernel = 3;
  std::vector<int> dilations;
  bool token_input = false;
  // format 1.2 (absent from older exports: these defaults, format 1.1's head)
  int history = 1;
  bool soft_prior = false;
  double empty_scale = 1.0;
  bool head_unknown_only = false;
  bool rollout_feedback = true;
  bool uses_format_1_2() const {
    return history != 1 || soft_prior || empty_scale != 1.0 || head_unknown_only ||
           !rollout_feedback;
  }
};

// The roboocc-aligned block (occwm/model/aligned.py AlignedConfig).
struct AlignedConfig {
  std::array<int, 3> grid{};
  int num_classes = 0, pool = 2, history = 16, fusion_hidden = 0;
  double empty_scale = 0.8, prior_eps = 0.01;
  bool prior_known = false;           // absent from the first exports: false
  std::vector<int> fusion_dilations;  // voxel context blocks of the fusion (absent: none)
  double gate_power = 0.0;            // the residual gate, format 1.4 (absent: none, 1.3)
};

// `where` names the JSON object for messages (e.g. "model.json: config.tokenizer").
TokenizerConfig read_tokenizer_config(const nlohmann::json& j, const std::string& where);
WorldConfig read_world_config(const nlohmann::json& j, const std::string& where);
// Refuses a head the runtime cannot run (block other than "separable").
GeoConfig read_geo_config(const nlohmann::json& j, const std::string& where);
AlignedConfig read_aligned_config(const nlohmann::json& j, const std::string& where);

// Checked accessors: a missing key or a value of the wrong type throws FormatError.
int json_int(const nlohmann::json& j, const char* key, const std::string& where, int lo, int hi);
double json_number(const nlohmann::json& j, const char* key, const std::string& where);
std::string json_string(const nlohmann::json& j, const char* key, const std::string& where);
const nlohmann::json& json_member(const nlohmann::json& j, const char* key,
                                  const std::string& where);
const nlohmann::json& json_array(const nlohmann::json& j, const char* key,
                                 const std::string& where);

}  // namespace occwm::convert
