#include "occwm/synth/generator.h"

namespace occwm::synth {

Sequence generate_scene(std::uint64_t, const std::string& scene_id, const std::string& split,
                        const SynthOptions&) {
  Sequence s;
  s.scene_id = scene_id;
  s.split = split;
  s.classes = default_classes();
  return s;
}

}  // namespace occwm::synth
