#pragma once
// The points CSV (the layout of the paper's Table 2), parsed from text; reading the file is the caller's.
//
//   # comment lines start with '#'; blank lines are skipped
//   id,X,Y,Z,U,V,W,x,y,z[,target]
//   1,-32.253,367.453,506.016,89.621,2.382,171.804,-0.9581,0.0001,85.4521
//
// X..W: T_base_flange in the Epson convention (mm, deg); x, y, z: the fixed point in the sensor frame (mm);
// target: optional column, which fixed point (0..m-1), 0 when absent.

#include <string_view>
#include <vector>

#include "calib/observation.hpp"
#include "core/error.hpp"

namespace handeye {

// `source` names the text in messages ("points.csv:7: field 'U': expected a number, got '8.2.1'").
Result<std::vector<Observation>> parse_points_csv(std::string_view text, std::string_view source);

}  // namespace handeye
