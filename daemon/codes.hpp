#pragma once
// The one place where an error's kind becomes the code of its `ERR` reply (proto/PROTOCOL.md, "Error
// codes"). Requests the parser rejects carry their code already (400, 404, 413); this is for what goes
// wrong after that. Header-only, so that proto_test checks the table without linking the daemon.

#include "core/error.hpp"
#include "proto/protocol.hpp"

namespace handeye {

constexpr proto::Code protocol_code(ErrorKind kind) {
  switch (kind) {             // no default: -Wswitch names a kind added later
    case ErrorKind::invalid:  // a capture that cannot be measured, a solve the data cannot support
      return proto::Code::rejected;
    case ErrorKind::io:  // the daemon's own files (a full disk is no_space)
      return proto::Code::internal;
    case ErrorKind::timeout:
      return proto::Code::timeout;
    case ErrorKind::unavailable:
    case ErrorKind::device:  // the device is there but will not do it: to the PLC it is unavailable
      return proto::Code::unavailable;
    case ErrorKind::refused:
      return proto::Code::busy;
    case ErrorKind::not_found:
      return proto::Code::not_found;
    case ErrorKind::no_space:
      return proto::Code::no_space;
  }
  return proto::Code::internal;
}

}  // namespace handeye
