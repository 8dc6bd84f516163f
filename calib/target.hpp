#pragma once
// The targets of a hand-eye run (DESIGN.md 5 and 10). Each has its own frame:
// - The planar target (Wu et al. 2023): a solid black circle with guide lines through its centre on a
//   white plate. Frame G: origin at the circle centre, z_G the plate normal towards the sensor, x_G along
//   guide line 0; guide line k runs at k * 180 / guide_lines degrees from x_G.
// - The standard sphere of the paper's baseline: frame S at its centre (its orientation is unused).
// - The sawtooth gauge of the paper's Table 4: straight parallel crests. Frame W: x_W across the crests,
//   y_W along them, z_W up (towards the sensor); crest k (0..crests-1) is the line x_W = crest_x(k),
//   z_W = 0; the valleys between them lie height_mm lower, and the flanks are planes. Beyond the end
//   crests the profile falls to valley depth over half a pitch, and the gauge ends.

#include <algorithm>
#include <cmath>

namespace handeye {

struct TargetSpec {
  double diameter_mm = 35.0;
  int guide_lines = 9;
  double guide_line_width_mm = 0.4;
  double plate_size_mm = 160.0;  // square plate, centred on the circle

  double radius_mm() const { return diameter_mm / 2.0; }
};

struct SphereSpec {
  double diameter_mm = 30.0;

  double radius_mm() const { return diameter_mm / 2.0; }
};

struct SawtoothSpec {
  double pitch_mm = 20.0;
  int crests = 10;
  double height_mm = 8.0;
  double width_mm = 60.0;  // length of the crests (along y_W)

  double crest_x(int k) const { return (k - (crests - 1) / 2.0) * pitch_mm; }
  // Half the gauge's extent across the crests (x_W).
  double half_length_mm() const { return crests * pitch_mm / 2.0; }
  // The surface height z_W at x_W (on the gauge: |x| <= half_length_mm()).
  double height_at(double x_mm) const {
    const int k = std::clamp(static_cast<int>(std::lround((x_mm - crest_x(0)) / pitch_mm)), 0, crests - 1);
    const double half = pitch_mm / 2.0;
    return -height_mm * std::min(std::abs(x_mm - crest_x(k)), half) / half;
  }
};

enum class TargetKind { circle, chessboard, sphere, sawtooth };

}  // namespace handeye
