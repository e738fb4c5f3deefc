// occwm inspect on a session snapshot (.occsnap).
#pragma once

#include <string>

namespace occwm::cli {

// Whether the file carries the snapshot identifier ("OCSN" at byte 4).
bool is_snapshot_file(const std::string& path);
// Prints the snapshot's own description (text, or one JSON object); FormatError when damaged.
void inspect_snapshot(const std::string& path, bool as_json);

}  // namespace occwm::cli
