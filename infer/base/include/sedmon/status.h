#pragma once
// Status and StatusOr<T>: how every sedmon library reports an error. A Status is one pointer, null
// when OK (leveldb's representation): returning OK is a store and its destruction a test, which the
// daemon's per-sample path does several times per sample. An error owns its code and a message
// that names the bad input: file, line or byte offset, field, and what was expected. Never thrown.
// Thread-safety: values; no shared state.

#include <optional>
#include <string>
#include <utility>
#include <variant>

namespace sed {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument,     // a bad input: file contents, flag, message
  kNotFound,            // a file, interaction, model or field that does not exist
  kIoError,             // the operating system refused (open, write, rename)
  kOutOfRange,          // a value outside its allowed range, a limit crossed
  kFailedPrecondition,  // called in the wrong state (samples before hello)
  kResourceExhausted,   // a bounded resource is full (queue, sessions)
  kUnimplemented,
  kInternal,  // a bug, or an exception from a library we call
};

const char* StatusCodeName(StatusCode code);

class [[nodiscard]] Status {
 public:
  Status() = default;
  // kOk with a message is OK, and keeps no message.
  Status(StatusCode code, std::string message)
      : state_(code == StatusCode::kOk ? nullptr : new State{code, std::move(message)}) {}
  Status(const Status& other) : state_(other.state_ ? new State(*other.state_) : nullptr) {}
  Status(Status&& other) noexcept : state_(other.state_) { other.state_ = nullptr; }
  Status& operator=(const Status& other) {
    if (this != &other) {
      State* copy = other.state_ ? new State(*other.state_) : nullptr;
      delete state_;
      state_ = copy;
    }
    return *this;
  }
  Status& operator=(Status&& other) noexcept {
    if (this != &other) {
      delete state_;
      state_ = other.state_;
      other.state_ = nullptr;
    }
    return *this;
  }
  ~Status() { delete state_; }

  static Status Ok() { return Status(); }
  static Status InvalidArgument(std::string m) {
    return {StatusCode::kInvalidArgument, std::move(m)};
  }
  static Status NotFound(std::string m) { return {StatusCode::kNotFound, std::move(m)}; }
  static Status IoError(std::string m) { return {StatusCode::kIoError, std::move(m)}; }
  static Status OutOfRange(std::string m) { return {StatusCode::kOutOfRange, std::move(m)}; }
  static Status FailedPrecondition(std::string m) {
    return {StatusCode::kFailedPrecondition, std::move(m)};
  }
  static Status ResourceExhausted(std::string m) {
    return {StatusCode::kResourceExhausted, std::move(m)};
  }
  static Status Unimplemented(std::string m) { return {StatusCode::kUnimplemented, std::move(m)}; }
  static Status Internal(std::string m) { return {StatusCode::kInternal, std::move(m)}; }

  bool ok() const { return state_ == nullptr; }
  StatusCode code() const { return state_ ? state_->code : StatusCode::kOk; }
  // Empty when OK.
  const std::string& message() const;
  // "OK" or "<code name>: <message>".
  std::string ToString() const;

  // Returns a copy whose message is "<context>: <message>" (no-op when ok).
  Status WithContext(const std::string& context) const;

 private:
  struct State {
    StatusCode code;
    std::string message;
  };
  State* state_ = nullptr;  // owned; null: OK. A moved-from Status is OK.
};

// Either a value or a non-OK Status. REQUIRES: value() only when ok().
template <typename T>
class [[nodiscard]] StatusOr {
 public:
  StatusOr(Status status) : status_(std::move(status)) {  // NOLINT: implicit by design
    if (status_.ok()) status_ = Status::Internal("StatusOr constructed from an OK status");
  }
  StatusOr(T value) : value_(std::move(value)) {}  // NOLINT: implicit by design

  bool ok() const { return status_.ok(); }
  const Status& status() const { return status_; }
  T& value() & { return *value_; }
  const T& value() const& { return *value_; }
  T&& value() && { return std::move(*value_); }
  T* operator->() { return &*value_; }
  const T* operator->() const { return &*value_; }
  T& operator*() & { return *value_; }
  const T& operator*() const& { return *value_; }

 private:
  Status status_;
  std::optional<T> value_;
};

}  // namespace sed

#define SED_CONCAT_INNER(a, b) a##b
#define SED_CONCAT(a, b) SED_CONCAT_INNER(a, b)

// Returns from the enclosing function when `expr` (a Status) is not OK.
#define SED_RETURN_IF_ERROR(expr)              \
  do {                                         \
    ::sed::Status sed_status_ = (expr);        \
    if (!sed_status_.ok()) return sed_status_; \
  } while (0)

// `lhs = value of expr (a StatusOr)`, or returns its status from the enclosing function.
#define SED_ASSIGN_OR_RETURN(lhs, expr) \
  SED_ASSIGN_OR_RETURN_IMPL(SED_CONCAT(sed_statusor_, __LINE__), lhs, expr)
#define SED_ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                              \
  if (!tmp.ok()) return tmp.status();             \
  lhs = std::move(tmp).value()
