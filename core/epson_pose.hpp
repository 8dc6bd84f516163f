#pragma once
// The Epson RC+ robot pose convention, converted to and from SE(3) in one place.
//
// An Epson pose X, Y, Z, U, V, W is T_base_flange (Tool 0) with position in mm and orientation in degrees,
// R = Rz(U) * Ry(V) * Rx(W): roll U about Z, then pitch V about the new Y, then yaw W about the new X
// (moving axes; Epson RC+ manual, "Robot Coordinate Systems"). The same convention describes a tool offset
// for TLSet (T_flange_tool). Degrees exist only in this struct; everything else uses radians.

#include <Eigen/Geometry>
#include <optional>
#include <string_view>

namespace handeye {

struct EpsonPose {
  double x_mm = 0.0;
  double y_mm = 0.0;
  double z_mm = 0.0;
  double u_deg = 0.0;
  double v_deg = 0.0;
  double w_deg = 0.0;

  Eigen::Isometry3d to_isometry() const;

  // Inverse of to_isometry() for any rotation. Angles come back wrapped to (-180, 180] with V in
  // [-90, 90]. At gimbal lock (V = +-90) only U -+ W is defined; then U = 0 and W carries the rotation.
  // Near the lock U and W are individually ill-conditioned, but the pose they give stays exact.
  static EpsonPose from_isometry(const Eigen::Isometry3d& T);
};

// A pose as text, "X Y Z U V W" (mm, deg; spaces or commas between, as the controller prints it): the
// pose server's POSE reply after its first word. Six numbers, each finite, or nothing.
std::optional<EpsonPose> parse_epson_pose(std::string_view text);

// Wraps an angle in degrees to (-180, 180].
double wrap_deg(double angle_deg);

}  // namespace handeye
