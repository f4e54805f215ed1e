#pragma once
// Status and Result<T>: the one error style of every layer (STYLE.md "Errors").
// Result's surface stays close to std::expected so that moving to it later is
// a rename: has_value()/ok(), value(), error()/status(), operator*, operator->.

#include <cassert>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>

namespace oltsm::core {

// Never renumber: the codes cross every layer and map to HTTP in one function
// (api/problem.cc).
enum class StatusCode : int {
  kOk = 0,
  kInvalidArgument = 1,
  kUnauthenticated = 2,
  kPermissionDenied = 3,
  kNotFound = 4,
  kMethodNotAllowed = 5,
  kAlreadyExists = 6,
  kFailedPrecondition = 7,
  kPayloadTooLarge = 8,
  kUnsupportedMediaType = 9,
  kResourceExhausted = 10,
  kHeaderTooLarge = 11,
  kUnavailable = 12,
  kInternal = 13,
  kDataLoss = 14,
};

// Returns the stable lower-case name of `code` ("invalid_argument", ...).
const char* StatusCodeName(StatusCode code);

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message, std::string field = {})
      : code_(code), message_(std::move(message)), field_(std::move(field)) {}

  static Status Ok() { return Status(); }

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  // The offending input, as a JSON pointer or a parameter name; may be empty.
  const std::string& field() const { return field_; }
  // Retry hint for kUnavailable / kResourceExhausted, in milliseconds; 0 = none.
  int retry_after_ms() const { return retry_after_ms_; }
  Status& WithRetryAfterMs(int ms) {
    retry_after_ms_ = ms;
    return *this;
  }
  // Prefixes the field with `prefix` (e.g. "/frames/3" + "/detections/0/score").
  Status WithFieldPrefix(const std::string& prefix) const {
    Status s = *this;
    s.field_ = prefix + field_;
    return s;
  }

  std::string ToString() const;

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
  std::string field_;
  int retry_after_ms_ = 0;
};

inline Status InvalidArgument(std::string message, std::string field = {}) {
  return Status(StatusCode::kInvalidArgument, std::move(message), std::move(field));
}
inline Status NotFound(std::string message) { return Status(StatusCode::kNotFound, std::move(message)); }
inline Status AlreadyExists(std::string message) {
  return Status(StatusCode::kAlreadyExists, std::move(message));
}
inline Status FailedPrecondition(std::string message) {
  return Status(StatusCode::kFailedPrecondition, std::move(message));
}
inline Status Unavailable(std::string message, int retry_after_ms = 1000) {
  return Status(StatusCode::kUnavailable, std::move(message)).WithRetryAfterMs(retry_after_ms);
}
inline Status Internal(std::string message) { return Status(StatusCode::kInternal, std::move(message)); }
inline Status DataLoss(std::string message) { return Status(StatusCode::kDataLoss, std::move(message)); }

// A value or a non-OK Status.
template <typename T>
class [[nodiscard]] Result {
  static_assert(!std::is_same_v<T, Status>, "Result<Status> is meaningless");

 public:
  Result(T value) : v_(std::move(value)) {}  // NOLINT: implicit like expected
  Result(Status status) : v_(std::move(status)) {  // NOLINT
    assert(!std::get<Status>(v_).ok() && "Result built from an OK status");
  }

  bool ok() const { return std::holds_alternative<T>(v_); }
  bool has_value() const { return ok(); }
  explicit operator bool() const { return ok(); }

  const T& value() const& {
    assert(ok());
    return std::get<T>(v_);
  }
  T& value() & {
    assert(ok());
    return std::get<T>(v_);
  }
  T&& value() && {
    assert(ok());
    return std::get<T>(std::move(v_));
  }
  const T& operator*() const& { return value(); }
  T& operator*() & { return value(); }
  const T* operator->() const { return &value(); }
  T* operator->() { return &value(); }

  // The error; Status::Ok() when a value is held.
  Status status() const { return ok() ? Status::Ok() : std::get<Status>(v_); }
  const Status& error() const {
    assert(!ok());
    return std::get<Status>(v_);
  }
  template <typename U>
  T value_or(U&& fallback) const& {
    return ok() ? std::get<T>(v_) : static_cast<T>(std::forward<U>(fallback));
  }

 private:
  std::variant<T, Status> v_;
};

}  // namespace oltsm::core

// Returns early from the enclosing function when `expr` is not OK.
#define OLTSM_RETURN_IF_ERROR(expr)                   \
  do {                                                \
    ::oltsm::core::Status oltsm_status_ = (expr);     \
    if (!oltsm_status_.ok()) return oltsm_status_;    \
  } while (false)
