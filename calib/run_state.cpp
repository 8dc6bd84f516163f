#include "calib/run_state.hpp"

#include <array>
#include <utility>

namespace handeye {
namespace {

using S = RunState;
using E = RunEvent;

struct Transition {
  S from;
  E event;
  S to;
};

// Every transition there is; anything else is refused.
constexpr Transition kTransitions[] = {
    {S::running, E::poses_done, S::solving}, {S::running, E::fault, S::error},
    {S::running, E::abort, S::aborted},      {S::running, E::stop, S::interrupted},
    {S::solving, E::accepted, S::done},      {S::solving, E::rejected, S::failed},
    {S::solving, E::fault, S::error},        {S::solving, E::stop, S::interrupted},
    {S::manual, E::capture, S::manual},      {S::done, E::capture, S::manual},
    {S::failed, E::capture, S::manual},      {S::error, E::capture, S::manual},
    {S::manual, E::solve, S::solving},       {S::done, E::solve, S::solving},
    {S::failed, E::solve, S::solving},       {S::error, E::solve, S::solving},
    {S::aborted, E::solve, S::solving},      {S::interrupted, E::solve, S::solving},
    {S::error, E::resume, S::running},       {S::aborted, E::resume, S::running},
    {S::interrupted, E::resume, S::running}, {S::failed, E::resume, S::running},
};

constexpr std::array<std::pair<S, std::string_view>, 9> kStateNames{{
    {S::manual, "manual"},
    {S::running, "running"},
    {S::solving, "solving"},
    {S::done, "done"},
    {S::failed, "failed"},
    {S::error, "error"},
    {S::aborted, "aborted"},
    {S::interrupted, "interrupted"},
    {S::broken, "broken"},
}};

}  // namespace

std::optional<RunState> next_state(RunState state, RunEvent event) {
  for (const Transition& t : kTransitions)
    if (t.from == state && t.event == event) return t.to;
  return std::nullopt;
}

std::string_view to_string(RunState state) {
  for (const auto& [s, name] : kStateNames)
    if (s == state) return name;
  return "error";
}

std::optional<RunState> parse_run_state(std::string_view text) {
  for (const auto& [s, name] : kStateNames)
    if (name == text) return s;
  return std::nullopt;
}

std::string_view to_string(RunPhase phase) {
  switch (phase) {
    case RunPhase::idle:
      return "idle";
    case RunPhase::moving:
      return "moving";
    case RunPhase::settling:
      return "settling";
    case RunPhase::grabbing:
      return "grabbing";
    case RunPhase::processing:
      return "processing";
    case RunPhase::solving:
      return "solving";
  }
  return "idle";
}

std::string_view to_string(RunKind kind) {
  switch (kind) {
    case RunKind::automatic:
      return "auto";
    case RunKind::manual:
      return "manual";
    case RunKind::sensor:
      return "sensor";
    case RunKind::verify:
      return "verify";
    case RunKind::robot:
      return "robot";
  }
  return "auto";
}

std::optional<RunKind> parse_run_kind(std::string_view text) {
  for (const RunKind k :
       {RunKind::automatic, RunKind::manual, RunKind::sensor, RunKind::verify, RunKind::robot})
    if (to_string(k) == text) return k;
  return std::nullopt;
}

std::string_view resume_command(RunKind kind) {
  switch (kind) {
    case RunKind::sensor:
      return "SENSOR START";
    case RunKind::verify:
      return "VERIFY START";
    case RunKind::robot:
      return "ROBOT START";
    case RunKind::automatic:
    case RunKind::manual:
      break;
  }
  return "CALIB START";
}

bool is_hand_eye(RunKind kind) {
  return kind == RunKind::automatic || kind == RunKind::manual;
}

StatusState status_state(std::optional<RunState> state) {
  if (!state) return StatusState::idle;
  switch (*state) {
    case S::manual:
    case S::interrupted:
      return StatusState::idle;
    case S::running:
      return StatusState::running;
    case S::solving:
      return StatusState::solving;
    case S::done:
    case S::failed:
      return StatusState::done;
    case S::error:
    case S::broken:
      return StatusState::error;
    case S::aborted:
      return StatusState::aborted;
  }
  return StatusState::error;
}

std::string_view to_string(StatusState state) {
  switch (state) {
    case StatusState::idle:
      return "idle";
    case StatusState::running:
      return "running";
    case StatusState::solving:
      return "solving";
    case StatusState::done:
      return "done";
    case StatusState::error:
      return "error";
    case StatusState::aborted:
      return "aborted";
  }
  return "error";
}

std::string_view status_word(std::optional<RunState> state) {
  return to_string(status_state(state));
}

}  // namespace handeye
