// Block-by-block inspection of a session's computation (parity tests, debugging). A tracer set
// with Session::set_trace is called synchronously after every block the golden vectors record
// (docs/export-format.md "Golden vectors"); it must not throw and should not block.
#pragma once

namespace occwm {

// A channels-last feature map: value (x, y, c) at
// data[((x + pad) * (w + 2 pad) + y + pad) * stride + c].
struct TraceTensor {
  const char* name = "";  // the reference module name, e.g. "encoder.layers.0.hsta"
  bool world = false;     // world model block (else tokenizer)
  long frame = 0;         // world frame index since reset (the step's input frame); 0 otherwise
  const float* data = nullptr;
  int h = 0, w = 0, pad = 0, stride = 0, channels = 0;

  [[nodiscard]] float value(int x, int y, int c) const {
    return data[(static_cast<long>(x + pad) * (w + 2 * pad) + (y + pad)) * stride + c];
  }
};

class BlockTrace {
 public:
  virtual ~BlockTrace() = default;
  virtual void on_block(const TraceTensor& tensor) noexcept = 0;
};

}  // namespace occwm
