#pragma once
// The Modbus TCP register map of DESIGN.md sections 11 and 14, for PLCs that would rather move registers
// than parse text. Holding registers from address 0 (PDU addressing; "40001" in the 1-based convention):
//
//   0      command, written by the PLC: 1 CALIB START, 2 CALIB ABORT, 3 VERIFY START, 4 SENSOR START,
//          5 LASER ON, 6 LASER OFF, 7 ROBOT START, 8 TEACH; the daemon sets it back to 0 once it has
//          answered the command
//   1      state: 0 idle, 1 running, 2 solving, 3 done, 4 error, 5 aborted (STATUS state=)
//   2, 3   progress: poses done, poses planned
//   4      last error code: 0 none, else the line protocol's code (409, 503, ...)
//   5-6    K of the active result, micrometres
//   7-18   the active result's tool: X, Y, Z in micrometres, U, V, W in millidegrees
//   19     a counter that goes up by one each time a new result is published
//   20     alarm bits (DESIGN.md 14), read-only: 0, as nothing sets them yet (the drift check will)
//   21     the target of commands 3 and 8, written by the PLC before register 0: an index into
//          proto::kTaughtTargets (0 circle, 1 sphere, 2 sawtooth, 3 chessboard, 4 chessboard_2); 0, the
//          circle, until written, as command 3 always was
//
// 32-bit values are signed (two's complement), two registers, high word first; a value not known (no
// result yet) is 0. Pure: values in, registers out.

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

#include "proto/protocol.hpp"

namespace handeye::proto::modbus {

inline constexpr std::uint16_t kDefaultPort = 5021;
inline constexpr int kCommand = 0, kState = 1, kProgressDone = 2, kProgressTotal = 3, kErrorCode = 4, kK = 5,
                     kTool = 7, kResultCounter = 19, kAlarms = 20, kTarget = 21, kRegisterCount = 22;

enum class Command : std::uint16_t {
  none = 0,
  calib_start = 1,
  calib_abort = 2,
  verify_start = 3,
  sensor_start = 4,
  laser_on = 5,
  laser_off = 6,
  robot_start = 7,
  teach = 8,
};

// Register 1: STATUS's state, as a number.
enum class State : std::uint16_t { idle = 0, running = 1, solving = 2, done = 3, error = 4, aborted = 5 };

// What the registers show: the daemon's state, progress, the last error and the result.
struct Snapshot {
  State state = State::idle;
  int progress_done = 0, progress_total = 0;
  int error_code = 0;
  std::optional<double> K_mm;
  std::optional<std::array<double, 6>> tool;  // X, Y, Z (mm), U, V, W (deg)
  std::uint16_t result_counter = 0;
};

using Registers = std::array<std::uint16_t, kRegisterCount>;

// Registers 1..20 from the snapshot; the PLC's registers 0 (the command) and 21 (the target) are 0.
Registers encode(const Snapshot& s);
// The int32 at registers r, r+1 (high word first).
std::int32_t int32_at(const Registers& registers, int r);

// The line-protocol request a command stands for, on `target` (register 21) where it takes one; nothing
// for 0; an error for a command or a target outside the map, or a target the command does not take.
std::expected<std::optional<Request>, ProtoError> command_request(std::uint16_t command,
                                                                  std::uint16_t target);

}  // namespace handeye::proto::modbus
