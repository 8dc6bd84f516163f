#pragma once
// Errors that come from outside the program (a file, a device, the PLC, the data itself) travel as values:
// Result<T> holds either the value or an Error with a kind, set where the error arises, and a message fit
// for the operator. Behaviour (a protocol code, a retry) follows the kind, never the text. Bugs assert.

#include <expected>
#include <string>
#include <string_view>

namespace handeye {

enum class ErrorKind {
  invalid,      // bad input: a file's content, the configuration, a request, data that cannot be used
  io,           // the file system failed: missing file, permissions, disk full
  timeout,      // a device did not answer in time
  unavailable,  // a device cannot be reached: connection refused or lost, unplugged, no such device
  device,       // a device answered with an error of its own (a controller error, a Modbus exception)
  refused,      // not now: the state of the cell or a limit forbids it
  not_found,    // what was named does not exist (a run, a capture)
  no_space,     // the disk is full (or the data directory's limit reached): nothing more can be kept
};

std::string_view to_string(ErrorKind kind);

struct Error {
  ErrorKind kind = ErrorKind::invalid;
  std::string message;
};

template <typename T>
using Result = std::expected<T, Error>;

inline std::unexpected<Error> fail(ErrorKind kind, std::string message) {
  return std::unexpected(Error{kind, std::move(message)});
}

// The same error, its message prefixed with where it happened ("robot: ").
inline std::unexpected<Error> fail(const Error& cause, std::string_view context) {
  return std::unexpected(Error{cause.kind, std::string(context) + cause.message});
}

inline std::string_view to_string(ErrorKind kind) {
  switch (kind) {
    case ErrorKind::invalid:
      return "invalid";
    case ErrorKind::io:
      return "io";
    case ErrorKind::timeout:
      return "timeout";
    case ErrorKind::unavailable:
      return "unavailable";
    case ErrorKind::device:
      return "device";
    case ErrorKind::refused:
      return "refused";
    case ErrorKind::not_found:
      return "not_found";
    case ErrorKind::no_space:
      return "no_space";
  }
  return "invalid";
}

}  // namespace handeye
