#pragma once
// The model file's metadata from model.json and the converter's options.
#include <flatbuffers/flatbuffers.h>

#include <nlohmann/json.hpp>
#include <string>

#include "occwm/convert/convert.h"
#include "occwm_generated.h"

namespace occwm::convert {

// model.json's provenance with the options' JSON object merged over it (its keys win).
nlohmann::json merged_provenance(const nlohmann::json& doc, const ConvertOptions& options);

flatbuffers::Offset<occwm::fbs::model::Metadata> build_metadata(flatbuffers::FlatBufferBuilder& fb,
                                                                const nlohmann::json& doc,
                                                                const ConvertOptions& options,
                                                                int max_history);

}  // namespace occwm::convert
