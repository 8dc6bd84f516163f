#pragma once
// The six joint angles of an arm as its controller reports them (degrees; Epson `Agl(1..6)`), beside the
// flange pose the controller computes from them with its nominal model (DESIGN.md 13). Degrees here, as
// the controller speaks; a robot model converts.

#include <array>

namespace handeye {

using Joints = std::array<double, 6>;

}  // namespace handeye
