#pragma once
// The planar calibration target (Wu et al. 2023): a solid black circle with guide lines through its
// centre on a white plate. Frame G: origin at the circle centre, z_G the plate normal towards the sensor,
// x_G along guide line 0; guide line k runs at k * 180 / guide_lines degrees from x_G.

namespace handeye {

struct TargetSpec {
  double diameter_mm = 35.0;
  int guide_lines = 9;
  double guide_line_width_mm = 0.4;
  double plate_size_mm = 160.0;  // square plate, centred on the circle

  double radius_mm() const { return diameter_mm / 2.0; }
};

}  // namespace handeye
