#pragma once
// Status and StatusOr<T>: how every sedmon library reports an error. A Status is cheap to return
// (one pointer-sized code plus a string only on error), is never thrown, and carries a message that
// names the bad input: file, line or byte offset, field, and what was expected.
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
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}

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

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  // "OK" or "<code name>: <message>".
  std::string ToString() const;

  // Returns a copy whose message is "<context>: <message>" (no-op when ok).
  Status WithContext(const std::string& context) const;

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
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
