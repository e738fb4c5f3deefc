#pragma once
// How a loaded model holds its file's bytes (Model::load, load_model, occwm_model_load_ex).

namespace occwm {

enum class LoadMode {
  // mmap, read-only and private: no copy, the pages are shared with the page cache (the
  // default; what lets a 5 MB model load in milliseconds and share memory between processes).
  // The file must not be truncated or rewritten in place while a model from it lives:
  // truncation makes a later weight access fault (SIGBUS), an in-place rewrite changes the
  // weights under the running model without any check (docs/runtime.md, "Model files").
  kMap,
  // Read into the process's own memory once at load: afterwards the file may be truncated,
  // rewritten or deleted without effect on the loaded model. Costs a copy of the file.
  kCopy,
};

struct LoadOptions {
  LoadMode mode = LoadMode::kMap;
};

}  // namespace occwm
