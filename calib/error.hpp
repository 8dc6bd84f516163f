#pragma once
// Errors that come from outside the program (a file, a device, the PLC, the data itself) travel as values:
// Result<T> holds either the value or an Error with a message fit for the operator. Bugs assert instead.

#include <expected>
#include <string>

namespace handeye {

struct Error {
  std::string message;
};

template <typename T>
using Result = std::expected<T, Error>;

inline std::unexpected<Error> fail(std::string message) {
  return std::unexpected(Error{std::move(message)});
}

}  // namespace handeye
