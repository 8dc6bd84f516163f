#pragma once
// The sawtooth gauge of the paper's Table 4 (DESIGN.md 10): crests found in laser profiles, mapped into
// the base frame with a hand-eye result X, and the distances between the crest lines measured.
//
// Why each crest is measured from poses of its own: crests seen in one profile keep their distances under
// any rigid transform, so they do not test X. A capture therefore contributes one crest point, the crest
// of its profile nearest x_L = 0 (where the plan aims a crest), and a crest line is fitted through the
// points of many captures, each from a pose turned and tilted differently. With a wrong X the points of
// one crest scatter and the lines move apart or together.
//
// Three steps, each usable alone (the CLI `handeye measure` and the daemon's verification run use all):
//   1. SawtoothPipeline::measure(laser_on): the stripe to laser-plane points (x_L, z_L), then
//      find_crests(): straight flanks, and crests where two flank lines meet convex towards the sensor.
//   2. The caller maps each accepted capture's p_sensor into the base frame: T_base_flange * X * p_sensor.
//   3. measure_gauge(): observations assigned to crests 0..n-1, parallel crest lines, their spacings, the
//      rounds and the paper's EF, CD, AB; measure_json() gives "handeye-measure/1".
// And a PLY writer for the profile points in the base frame (to look at them in a point-cloud viewer).
// Pure: images and points in, measurements out; no files.

#include <Eigen/Core>
#include <limits>
#include <nlohmann/json_fwd.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "calib/laser_profile.hpp"
#include "calib/sensor_model.hpp"
#include "calib/stripe.hpp"
#include "calib/target.hpp"
#include "core/error.hpp"

namespace handeye {

inline constexpr std::string_view kMeasureFormat = "handeye-measure/1";

// ---- 1. One profile to its crests -------------------------------------------------------------------

// How a profile is cut into flanks and which corners count as crests. Lengths in mm on the laser plane.
struct CrestOptions {
  // Points farther apart than this along the profile start a new run (a shadow, the end of the gauge):
  // no flank spans a gap, but collinear pieces on either side of one are joined again.
  double gap_mm = 2.0;
  // A run is split where a point lies farther than this from the chord of its ends (Douglas-Peucker):
  // several times the stripe's noise, small against the gauge's height.
  double split_tolerance_mm = 0.15;
  // A piece with fewer points or shorter than this is not a flank (a stray point, a corner's rounding).
  int min_flank_points = 15;
  double min_flank_length_mm = 2.0;
  // Neighbouring pieces are one flank (split by a stray point or a gap) when their lines differ by less
  // than this angle and each one's centroid lies within split_tolerance_mm of the other's line.
  double merge_angle_deg = 3.0;
  // Points within this of either end of a flank are left out of its line: a real gauge's corners are
  // rounded and the stripe blurs there.
  double corner_trim_mm = 0.5;
  // A crest lies no farther than this beyond the last point of either flank (a shadowed corner is
  // extrapolated; two flanks with one missing between them are not a crest).
  double max_extrapolation_mm = 4.0;
  // The flanks must meet at the gauge's corner angle (2 atan(2 height / pitch) between the flank
  // directions, which a turned or tilted laser plane changes by a few degrees) within this.
  double max_corner_angle_error_deg = 15.0;
  // The crest used must lie within this of x_L = 0, well under half a pitch, so that a neighbour crest
  // is not taken for the one the pose aims at.
  double max_offset_mm = 6.0;
  // Largest accepted RMS distance of a flank's points from its line (the crest used, both flanks).
  double max_flank_rms_mm = 0.05;
  // Fewer profile points than this: nothing is measured.
  int min_profile_points = 50;

  Result<void> validate() const;
};

struct SawtoothOptions {
  StripeOptions stripe;
  CrestOptions crest;

  Result<void> validate() const;
};

// Why a capture gives no crest point. Behaviour follows this, never the reason text.
enum class CrestRejection {
  none,            // accepted: p_sensor is the crest nearest x_L = 0
  bad_image,       // not single-channel 8/16-bit of the sensor's size
  few_points,      // too little of the stripe (min_profile_points)
  no_crest,        // no crest within max_offset_mm of x_L = 0
  poor_flank_fit,  // the crest's flanks fit their lines worse than max_flank_rms_mm
};

std::string_view to_string(CrestRejection rejection);

// A straight flank: a least-squares line through its points (corners trimmed, stray points left out).
struct Flank {
  Eigen::Vector2d point = Eigen::Vector2d::Zero();       // on the line (its points' centroid), (x_L, z_L)
  Eigen::Vector2d direction = Eigen::Vector2d::UnitX();  // unit, along the profile (towards larger x_L)
  double rms_mm = 0.0;                                   // RMS distance of the points used from the line
  int points = 0;                                        // points used
  int first = 0, last = 0;                               // indices of its end points in the profile
};

// A crest: where two neighbouring flanks meet, convex towards the sensor (nearer it than both flanks).
struct Crest {
  Eigen::Vector2d point = Eigen::Vector2d::Zero();  // (x_L, z_L), mm
  int left = 0, right = 0;                          // its flanks (indices into the flanks, left < right)
  double left_rms_mm = 0.0, right_rms_mm = 0.0;     // the two flanks' RMS
  double angle_deg = 0.0;                           // angle between the two flank directions
};

struct CrestMeasurement {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

  CrestRejection rejection = CrestRejection::none;
  std::string reason;  // for the operator, empty when accepted
  bool accepted() const { return rejection == CrestRejection::none; }
  CrestMeasurement& reject(CrestRejection why, std::string text) {
    rejection = why;
    reason = std::move(text);
    return *this;
  }
  std::vector<Eigen::Vector2d> profile;  // the laser-plane points (x_L, z_L), mm, along the stripe
  std::vector<Flank> flanks;             // along the profile
  std::vector<Crest> crests;             // along the profile
  int nearest = -1;                      // index in crests of the crest nearest x_L = 0, -1: none
  Eigen::Vector3d p_sensor = Eigen::Vector3d::Constant(kNaN);  // that crest (x_L, 0, z_L), when accepted
};

// The crests of one profile: `profile` holds laser-plane points (x_L, z_L), mm, in their order along the
// stripe (x_L growing overall). The sensor looks along +z_L from near the origin, so a crest is where the
// profile turns towards it, whatever the profile's tilt.
CrestMeasurement find_crests(const std::vector<Eigen::Vector2d>& profile, const SawtoothSpec& gauge,
                             const CrestOptions& options);

// The image step: the stripe in a laser-on image to the laser-plane profile and its crests. Build one per
// sensor model and reuse it; measure() keeps no state, so one pipeline may serve several threads.
class SawtoothPipeline {
 public:
  // options must be valid (validate()).
  SawtoothPipeline(const SensorModel& sensor, const SawtoothSpec& gauge, const SawtoothOptions& options);

  // laser_on: single channel, 8 or 16 bit, of the sensor's size; anything else is a bad_image rejection.
  CrestMeasurement measure(const cv::Mat& laser_on) const;
  // Only the profile: (x_L, z_L) per stripe point, mm, x_L growing overall (empty for a bad image).
  std::vector<Eigen::Vector2d> profile(const cv::Mat& laser_on) const;

 private:
  LaserProfiler profiler_;
  SawtoothSpec gauge_;
  CrestOptions options_;
};

// ---- 3. The gauge measurement --------------------------------------------------------------------------

// One capture's crest in the base frame: T_base_flange * X * p_sensor, mm.
struct CrestObservation {
  std::string id;  // the capture's
  Eigen::Vector3d base = Eigen::Vector3d::Zero();
};

struct GaugeOptions {
  // An observation farther across than this (a fraction of the pitch) from every crest is unassigned.
  double assign_tolerance_pitch = 0.25;
  // The crest lines' direction comes from their points when these spread along them by at least this
  // (RMS about each crest's centroid) and lie on lines. A plan that aims every pose of a crest at one spot
  // gives no direction (the scatter is then X's error): the lines are then taken perpendicular to the
  // crests' centroid axis and to up_base, the way the gauge's top roughly faces in the base frame (a
  // table under a floor-mounted robot: +z).
  double min_along_spread_mm = 2.0;
  Eigen::Vector3d up_base = Eigen::Vector3d::UnitZ();

  Result<void> validate() const;
};

struct GaugeReport {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

  struct Point {
    int observation = 0;  // index in the input (capture order)
    std::string id;
    Eigen::Vector3d base = Eigen::Vector3d::Zero();
  };
  struct CrestLine {
    int index = 0;                                    // 0..crests-1 across the gauge
    std::vector<Point> points;                        // capture order; the k-th belongs to round k
    Eigen::Vector3d point = Eigen::Vector3d::Zero();  // on the line: the points' centroid, base, mm
    double rms_mm = 0.0;                              // RMS distance of the points from the line
  };
  struct Spacing {
    int from = 0, to = 0;  // crest indices, from < to
    double nominal_mm = 0.0;
    double measured_mm = 0.0;  // distance between the two (parallel) crest lines
  };
  struct RoundValue {
    int round = 0;
    double measured_mm = 0.0;
  };
  // One of the paper's Table 4 distances (EF, CD, AB: 1, 4 and 9 pitches on the 10-crest gauge).
  struct Distance {
    std::string name;
    int from = 0, to = 0;
    double nominal_mm = 0.0;
    double measured_mm = kNaN;  // mean over the rounds that have both crests; NaN: none has
    double rmse_mm = kNaN;      // RMS of (round value - nominal) over those rounds
    std::vector<RoundValue> rounds;
  };
  struct Round {
    int round = 0;
    std::vector<std::pair<int, Point>> crests;  // (crest index, its point in this round), by index
  };
  struct Unassigned {
    Point point;
    std::string reason;
  };

  Eigen::Vector3d direction = Eigen::Vector3d::UnitY();  // common direction of the crest lines, unit
  bool direction_from_crests = true;  // false: assumed from up_base (GaugeOptions), the points gave none
  Eigen::Vector3d across = Eigen::Vector3d::UnitX();  // unit, perpendicular to it, towards crest n-1
  std::vector<CrestLine> crests;                      // the crests observed, by index
  std::vector<Spacing> spacings;                      // every pair of observed crests
  double rmse_mm = kNaN;                              // RMS of (measured - nominal) over the spacings
  std::vector<Distance> table4;                       // EF, CD, AB: those the gauge has
  std::vector<Round> rounds;
  std::vector<Unassigned> unassigned;
  int crests_on_gauge = 0;  // the gauge's n
};

// Observations in capture order. Each is assigned to a crest by its position across the crests (the
// direction from the data: principal axes, then the crest lines' own), index 0 at the end the first
// observation lies in (the plan's crest order); an observation within no crest's tolerance, or beyond
// the gauge's n crests, is unassigned and not used. The lines share one direction (pooled scatter of the
// crests' points, or assumed: see GaugeOptions). Spacings are between lines; a round's distances are between
// its two points, perpendicular to the common direction. Errors (invalid): a bad spec or options, a point not
// finite, fewer than two crests observed, or no direction (see GaugeOptions).
Result<GaugeReport> measure_gauge(const std::vector<CrestObservation>& observations,
                                  const SawtoothSpec& gauge, const GaugeOptions& options = {});

// "handeye-measure/1" (DESIGN.md 10): {"format", "crests": [{"index", "points_base", "ids", "line":
// {"point", "direction"}, "rms_mm"}], "spacings": [{"from", "to", "nominal_mm", "measured_mm"}],
// "rmse_mm", "table4": {"EF": {"from", "to", "nominal_mm", "measured_mm", "rmse_mm", "rounds":
// [{"round", "measured_mm"}]}, "CD", "AB"}, "rounds": [{"round", "crests": [{"index", "id", "point"}]}],
// "unassigned": [{"id", "point", "reason"}], "direction", "direction_from" ("crests" or "assumed"),
// "across", "crests_on_gauge"}. Not measured: null.
nlohmann::json measure_json(const GaugeReport& report);

// ---- PLY ---------------------------------------------------------------------------------------------

enum class PlyEncoding { binary_little_endian, ascii };

struct PlyPoint {
  Eigen::Vector3d base = Eigen::Vector3d::Zero();  // mm (written as float)
  int capture = 0;                                 // index into capture_ids
};

// The bytes of a PLY file: vertex properties x y z (float) and capture (int); `comment capture I ID`
// header lines give each index's capture id. Error (invalid): an id with a control character (it would
// break the header's lines). capture indices must be valid (a bug otherwise).
Result<std::string> ply_file(const std::vector<PlyPoint>& points, const std::vector<std::string>& capture_ids,
                             PlyEncoding encoding);

}  // namespace handeye
