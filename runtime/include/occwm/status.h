// The result of a step-path call (Session::observe / predict / rollout ...): a code and a
// message held in a fixed buffer, so that making or returning one never allocates or throws.
#pragma once

#include <cstddef>

namespace occwm {

enum class StatusCode : int {
  kOk = 0,
  kInvalidArgument = 1,     // a buffer of the wrong size, a label/token/pose out of range
  kFailedPrecondition = 2,  // a call in the wrong order (e.g. predict before any observe)
  kOutOfRange = 3,          // more than the session was planned for (e.g. rollout horizon)
  kUnsupported = 4,         // the model cannot do it (e.g. predict with a tokenizer-only model)
  kInternal = 5,            // a bug; please report
};

class Status {
 public:
  static constexpr std::size_t kMessageCapacity = 224;

  Status() noexcept = default;  // ok
  static Status ok() noexcept { return {}; }
  // printf-style message (truncated to kMessageCapacity - 1 characters).
  [[gnu::format(printf, 2, 3)]] static Status error(StatusCode code, const char* format,
                                                    ...) noexcept;

  [[nodiscard]] bool is_ok() const noexcept { return code_ == StatusCode::kOk; }
  explicit operator bool() const noexcept { return is_ok(); }
  [[nodiscard]] StatusCode code() const noexcept { return code_; }
  [[nodiscard]] const char* message() const noexcept { return message_; }

 private:
  StatusCode code_ = StatusCode::kOk;
  char message_[kMessageCapacity] = {};
};

const char* status_code_name(StatusCode code) noexcept;

}  // namespace occwm
