#include "calib/sawtooth.hpp"

#include <fmt/format.h>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <bit>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <numbers>
#include <optional>
#include <tuple>

namespace handeye {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

double cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// ---- Flanks ----

struct Line2 {
  Eigen::Vector2d point, direction;
};

// The total-least-squares line (principal axis) through at least two points.
Line2 principal_line(const std::vector<Eigen::Vector2d>& pts) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& p : pts) mean += p;
  mean /= static_cast<double>(pts.size());
  Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
  for (const Eigen::Vector2d& p : pts) S += (p - mean) * (p - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(S);
  return {mean, eig.eigenvectors().col(1)};
}

double distance_to(const Line2& line, const Eigen::Vector2d& p) {
  return std::abs(cross2(line.direction, p - line.point));
}

using Range = std::pair<int, int>;  // first and last index in the profile, inclusive

// Douglas-Peucker: profile[first..last] cut where a point lies farther than tol from the chord, until
// every piece is straight within tol. The cut point ends one piece and starts the next.
void split_run(const std::vector<Eigen::Vector2d>& p, int first, int last, double tol,
               std::vector<Range>& out) {
  const Eigen::Vector2d a = p[first], chord = p[last] - a;
  const double length = chord.norm();
  int worst = -1;
  double worst_mm = tol;
  for (int i = first + 1; i < last; ++i) {
    const double d = length > 0.0 ? std::abs(cross2(chord, p[i] - a)) / length : (p[i] - a).norm();
    if (d > worst_mm) worst_mm = d, worst = i;
  }
  if (worst < 0) {
    out.emplace_back(first, last);
    return;
  }
  split_run(p, first, worst, tol, out);
  split_run(p, worst, last, tol, out);
}

// Straight pieces long enough to be (part of) a flank, in profile order. Runs end at gaps.
std::vector<Range> straight_pieces(const std::vector<Eigen::Vector2d>& p, const CrestOptions& o) {
  std::vector<Range> pieces;
  int start = 0;
  for (int i = 1; i <= static_cast<int>(p.size()); ++i) {
    if (i < static_cast<int>(p.size()) && (p[i] - p[i - 1]).norm() <= o.gap_mm) continue;
    if (i - 1 > start) split_run(p, start, i - 1, o.split_tolerance_mm, pieces);
    start = i;
  }
  std::erase_if(pieces, [&](const Range& r) {
    return r.second - r.first + 1 < o.min_flank_points ||
           (p[r.second] - p[r.first]).norm() < o.min_flank_length_mm;
  });
  return pieces;
}

struct Piece {
  std::vector<Range> ranges;
  std::vector<Eigen::Vector2d> points;
  Line2 line;
};

Piece make_piece(const std::vector<Eigen::Vector2d>& p, std::vector<Range> ranges) {
  Piece piece{std::move(ranges), {}, {}};
  for (const Range& r : piece.ranges)
    piece.points.insert(piece.points.end(), p.begin() + r.first, p.begin() + r.second + 1);
  piece.line = principal_line(piece.points);
  return piece;
}

// Neighbouring pieces on one line are one flank: a stray point or a shadow cut it.
bool collinear(const Piece& a, const Piece& b, const CrestOptions& o) {
  const double angle = std::acos(std::min(1.0, std::abs(a.line.direction.dot(b.line.direction))));
  return angle < o.merge_angle_deg * kDeg && distance_to(a.line, b.line.point) < o.split_tolerance_mm &&
         distance_to(b.line, a.line.point) < o.split_tolerance_mm;
}

std::vector<Piece> merged_pieces(const std::vector<Eigen::Vector2d>& p, const CrestOptions& o) {
  std::vector<Piece> out;
  for (const Range& r : straight_pieces(p, o)) {
    Piece next = make_piece(p, {r});
    if (!out.empty() && collinear(out.back(), next, o)) {
      std::vector<Range> ranges = out.back().ranges;
      ranges.push_back(r);
      out.back() = make_piece(p, std::move(ranges));
    } else {
      out.push_back(std::move(next));
    }
  }
  return out;
}

// The flank's line: its points less those near its ends (the corners), then least squares with points
// beyond 3 robust sigma (stray points) left out until none is.
Flank fit_flank(const Piece& piece, const std::vector<Eigen::Vector2d>& profile, const CrestOptions& o) {
  Line2 line = piece.line;
  const Eigen::Vector2d run = profile[piece.ranges.back().second] - profile[piece.ranges.front().first];
  if (line.direction.dot(run) < 0.0) line.direction = -line.direction;
  double t_min = 0.0, t_max = 0.0;
  for (const Eigen::Vector2d& q : piece.points) {
    const double t = line.direction.dot(q - line.point);
    t_min = std::min(t_min, t), t_max = std::max(t_max, t);
  }
  std::vector<Eigen::Vector2d> used;
  for (const Eigen::Vector2d& q : piece.points) {
    const double t = line.direction.dot(q - line.point);
    if (t >= t_min + o.corner_trim_mm && t <= t_max - o.corner_trim_mm) used.push_back(q);
  }
  if (static_cast<int>(used.size()) < std::max(2, o.min_flank_points / 2)) used = piece.points;
  for (int round = 0; round < 5; ++round) {
    const Line2 fit = principal_line(used);
    line = {fit.point,
            fit.direction.dot(line.direction) < 0.0 ? Eigen::Vector2d(-fit.direction) : fit.direction};
    std::vector<double> r;
    for (const Eigen::Vector2d& q : used) r.push_back(distance_to(line, q));
    const double limit = std::max(3.0 * 1.4826 * median(r), 0.1 * o.split_tolerance_mm);
    std::vector<Eigen::Vector2d> kept;
    for (size_t i = 0; i < used.size(); ++i)
      if (r[i] <= limit) kept.push_back(used[i]);
    if (kept.size() == used.size() || kept.size() < 2) break;
    used = std::move(kept);
  }
  double sum = 0.0;
  for (const Eigen::Vector2d& q : used) sum += std::pow(distance_to(line, q), 2);
  return Flank{line.point,
               line.direction,
               std::sqrt(sum / static_cast<double>(used.size())),
               static_cast<int>(used.size()),
               piece.ranges.front().first,
               piece.ranges.back().second};
}

// The crest where flanks a and b (b after a along the profile) meet, if they do meet at one: at the
// gauge's corner angle, near both flanks' ends, and convex towards the sensor. The last is decided by
// geometry: the corner lies on the sensor's side (the origin's) of the chord between the two flanks,
// whatever the profile's tilt; a valley lies beyond it.
std::optional<Crest> crest_between(const std::vector<Flank>& flanks, int a, int b,
                                   const std::vector<Eigen::Vector2d>& profile, double corner_deg,
                                   const CrestOptions& o) {
  const Flank &A = flanks[a], &B = flanks[b];
  const double angle_deg = std::acos(std::clamp(A.direction.dot(B.direction), -1.0, 1.0)) / kDeg;
  if (std::abs(angle_deg - corner_deg) > o.max_corner_angle_error_deg) return std::nullopt;
  const double denom = cross2(A.direction, B.direction);
  if (std::abs(denom) < 1e-9) return std::nullopt;
  const Eigen::Vector2d c = A.point + cross2(B.point - A.point, B.direction) / denom * A.direction;
  if ((c - profile[A.last]).norm() > o.max_extrapolation_mm ||
      (c - profile[B.first]).norm() > o.max_extrapolation_mm)
    return std::nullopt;
  const Eigen::Vector2d chord = B.point - A.point;
  const double corner_side = cross2(chord, c - A.point), sensor_side = cross2(chord, -A.point);
  if (!(corner_side * sensor_side > 0.0)) return std::nullopt;
  return Crest{c, a, b, A.rms_mm, B.rms_mm, angle_deg};
}

Result<void> positive(double value, std::string_view name) {
  if (!(value > 0.0)) return fail(ErrorKind::invalid, fmt::format("{} must be > 0, got {}", name, value));
  return {};
}

}  // namespace

Result<void> CrestOptions::validate() const {
  for (const auto& [value, name] : {std::pair{gap_mm, "crest gap_mm"},
                                    {split_tolerance_mm, "crest split_tolerance_mm"},
                                    {min_flank_length_mm, "crest min_flank_length_mm"},
                                    {merge_angle_deg, "crest merge_angle_deg"},
                                    {max_extrapolation_mm, "crest max_extrapolation_mm"},
                                    {max_corner_angle_error_deg, "crest max_corner_angle_error_deg"},
                                    {max_offset_mm, "crest max_offset_mm"},
                                    {max_flank_rms_mm, "crest max_flank_rms_mm"}})
    if (auto ok = positive(value, name); !ok) return ok;
  if (!(corner_trim_mm >= 0.0)) return fail(ErrorKind::invalid, "crest corner_trim_mm must be >= 0");
  if (min_flank_points < 3) return fail(ErrorKind::invalid, "crest min_flank_points must be >= 3");
  if (min_profile_points < 2 * min_flank_points)
    return fail(ErrorKind::invalid, "crest min_profile_points must be >= 2 * min_flank_points");
  return {};
}

Result<void> SawtoothOptions::validate() const {
  if (auto ok = stripe.validate(); !ok) return ok;
  return crest.validate();
}

std::string_view to_string(CrestRejection rejection) {
  switch (rejection) {
    case CrestRejection::none:
      return "none";
    case CrestRejection::bad_image:
      return "bad_image";
    case CrestRejection::few_points:
      return "few_points";
    case CrestRejection::no_crest:
      return "no_crest";
    case CrestRejection::poor_flank_fit:
      return "poor_flank_fit";
  }
  return "none";
}

CrestMeasurement find_crests(const std::vector<Eigen::Vector2d>& profile, const SawtoothSpec& gauge,
                             const CrestOptions& o) {
  CrestMeasurement m;
  m.profile = profile;
  if (static_cast<int>(profile.size()) < o.min_profile_points)
    return m.reject(CrestRejection::few_points,
                    fmt::format("the stripe has {} points (need {})", profile.size(), o.min_profile_points));
  for (const Piece& piece : merged_pieces(profile, o)) m.flanks.push_back(fit_flank(piece, profile, o));
  const double corner_deg = 2.0 * std::atan(2.0 * gauge.height_mm / gauge.pitch_mm) / kDeg;
  for (int i = 0; i + 1 < static_cast<int>(m.flanks.size()); ++i)
    if (auto crest = crest_between(m.flanks, i, i + 1, profile, corner_deg, o)) m.crests.push_back(*crest);
  for (int i = 0; i < static_cast<int>(m.crests.size()); ++i)
    if (m.nearest < 0 || std::abs(m.crests[i].point.x()) < std::abs(m.crests[m.nearest].point.x()))
      m.nearest = i;
  if (m.nearest < 0 || std::abs(m.crests[m.nearest].point.x()) > o.max_offset_mm) {
    const std::string nearest =
        m.nearest < 0 ? "" : fmt::format("; the nearest at x_L = {:.2f} mm", m.crests[m.nearest].point.x());
    return m.reject(CrestRejection::no_crest,
                    fmt::format("no crest within {:.1f} mm of x_L = 0 ({} flanks, {} crests found{})",
                                o.max_offset_mm, m.flanks.size(), m.crests.size(), nearest));
  }
  const Crest& c = m.crests[m.nearest];
  if (std::max(c.left_rms_mm, c.right_rms_mm) > o.max_flank_rms_mm)
    return m.reject(
        CrestRejection::poor_flank_fit,
        fmt::format("the crest's flanks fit their lines to {:.3f} and {:.3f} mm RMS (limit {:.3f})",
                    c.left_rms_mm, c.right_rms_mm, o.max_flank_rms_mm));
  m.p_sensor = Eigen::Vector3d(c.point.x(), 0.0, c.point.y());
  return m;
}

SawtoothPipeline::SawtoothPipeline(const SensorModel& sensor, const SawtoothSpec& gauge,
                                   const SawtoothOptions& options)
    : profiler_(sensor, options.stripe), gauge_(gauge), options_(options.crest) {}

std::vector<Eigen::Vector2d> SawtoothPipeline::profile(const cv::Mat& laser_on) const {
  std::vector<Eigen::Vector2d> xz;
  if (!profiler_.check_image(laser_on)) return xz;
  for (const Eigen::Vector3d& p : profiler_.points(profiler_.pixels(laser_on))) xz.emplace_back(p.x(), p.z());
  // Along the stripe, x_L growing: the image's column order may run either way.
  if (xz.size() >= 2 && xz.front().x() > xz.back().x()) std::reverse(xz.begin(), xz.end());
  return xz;
}

CrestMeasurement SawtoothPipeline::measure(const cv::Mat& laser_on) const {
  if (auto ok = profiler_.check_image(laser_on); !ok) {
    CrestMeasurement m;
    return m.reject(CrestRejection::bad_image, ok.error().message);
  }
  return find_crests(profile(laser_on), gauge_, options_);
}

// ---- The gauge measurement ----

namespace {

// Which crest each observation lies on: its position across the crests (along `across`) against a comb of
// the gauge's pitch, the comb's phase from the data (circular mean, then the median offset).
struct Assignment {
  std::vector<int> index;        // per observation: crest 0..n-1, or -1
  std::vector<std::string> why;  // per observation: the reason when unassigned
  int assigned = 0;
  double rms_mm = 0.0;  // RMS offset across of the assigned from their crest's position
};

Assignment assign_crests(const std::vector<Eigen::Vector3d>& p, const Eigen::Vector3d& across,
                         const SawtoothSpec& g, double tol_mm) {
  const double pitch = g.pitch_mm;
  std::vector<double> s;
  double c = 0.0, sn = 0.0;
  for (const Eigen::Vector3d& q : p) {
    s.push_back(across.dot(q));
    c += std::cos(2.0 * std::numbers::pi * s.back() / pitch);
    sn += std::sin(2.0 * std::numbers::pi * s.back() / pitch);
  }
  double s0 = pitch * std::atan2(sn, c) / (2.0 * std::numbers::pi);
  auto tooth = [&](double v) { return std::llround((v - s0) / pitch); };
  auto offset = [&](double v) { return v - s0 - static_cast<double>(tooth(v)) * pitch; };
  for (int pass = 0; pass < 3; ++pass) {
    std::vector<double> near;
    for (double v : s)
      if (std::abs(offset(v)) <= tol_mm) near.push_back(offset(v));
    if (near.empty()) break;
    s0 += median(near);
  }
  // The n consecutive teeth that hold the most observations are the gauge's crests.
  std::vector<long long> teeth;
  for (double v : s)
    if (std::abs(offset(v)) <= tol_mm) teeth.push_back(tooth(v));
  const long long lowest = teeth.empty() ? 0 : *std::min_element(teeth.begin(), teeth.end());
  const long long highest = teeth.empty() ? 0 : *std::max_element(teeth.begin(), teeth.end());
  long long start = lowest, most = -1;
  for (long long w = lowest; w <= std::max(lowest, highest - g.crests + 1); ++w) {
    const long long count =
        std::count_if(teeth.begin(), teeth.end(), [&](long long k) { return k >= w && k < w + g.crests; });
    if (count > most) most = count, start = w;
  }
  Assignment a;
  double sum = 0.0;
  for (double v : s) {
    const long long k = tooth(v) - start;
    const double off = offset(v);
    const bool on_crest = std::abs(off) <= tol_mm, on_gauge = k >= 0 && k < g.crests;
    a.index.push_back(on_crest && on_gauge ? static_cast<int>(k) : -1);
    a.why.push_back(!on_crest   ? fmt::format("{:.2f} mm across from the nearest crest (tolerance {:.2f} mm)",
                                              std::abs(off), tol_mm)
                    : !on_gauge ? fmt::format("on a crest beyond the gauge's {}", g.crests)
                                : "");
    if (a.index.back() >= 0) ++a.assigned, sum += off * off;
  }
  a.rms_mm = a.assigned > 0 ? std::sqrt(sum / a.assigned) : 0.0;
  return a;
}

int crests_seen(const std::vector<int>& index) {
  std::vector<int> seen(index);
  std::erase(seen, -1);
  std::sort(seen.begin(), seen.end());
  return static_cast<int>(std::unique(seen.begin(), seen.end()) - seen.begin());
}

// A sign of its own for a direction, whatever the solver's: its largest component positive.
Eigen::Vector3d signed_direction(const Eigen::Vector3d& d) {
  Eigen::Index largest = 0;
  d.cwiseAbs().maxCoeff(&largest);
  return d(largest) < 0.0 ? Eigen::Vector3d(-d) : d;
}

// The principal axis of points (at least two).
Eigen::Vector3d principal_axis(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& q : points) mean += q;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& q : points) S += (q - mean) * (q - mean).transpose();
  return Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(S).eigenvectors().col(2);
}

struct Direction {
  Eigen::Vector3d d;
  bool from_crests = true;  // false: assumed, up x across
};

// The common direction of the crest lines. From the data when the crests' points spread along them: the
// principal axis of their pooled scatter (each crest's points about their own centroid), taken when it is
// a line (twice as long as wide), long enough, and not along the gauge. Otherwise (a plan that aims every
// pose of a crest at one spot: the scatter is then X's error, not the crest's direction) perpendicular to
// the crest centroids' axis and to up_base. `across`: the centroids' axis when fewer than two crests are
// seen.
std::optional<Direction> crest_direction(const std::vector<Eigen::Vector3d>& p, const std::vector<int>& index,
                                         int crests, Eigen::Vector3d across, const GaugeOptions& o) {
  std::vector<Eigen::Vector3d> sum(crests, Eigen::Vector3d::Zero());
  std::vector<int> count(crests, 0);
  for (size_t i = 0; i < p.size(); ++i)
    if (index[i] >= 0) sum[index[i]] += p[i], ++count[index[i]];
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  int n = 0;
  for (size_t i = 0; i < p.size(); ++i)
    if (index[i] >= 0) {
      const Eigen::Vector3d d = p[i] - sum[index[i]] / count[index[i]];
      S += d * d.transpose(), ++n;
    }
  std::vector<Eigen::Vector3d> centroids;
  for (int k = 0; k < crests; ++k)
    if (count[k] > 0) centroids.push_back(sum[k] / count[k]);
  if (centroids.size() >= 2) across = principal_axis(centroids);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(S);
  const Eigen::Vector3d d = eig.eigenvectors().col(2);
  const double l1 = eig.eigenvalues()(2), l2 = eig.eigenvalues()(1);
  if (n > 0 && std::sqrt(l1 / n) >= o.min_along_spread_mm && l1 >= 4.0 * l2 &&
      std::abs(d.dot(across)) <= std::cos(45.0 * kDeg))
    return Direction{signed_direction(d), true};
  const Eigen::Vector3d assumed = o.up_base.cross(across);
  if (assumed.norm() < 1e-6 * o.up_base.norm()) return std::nullopt;
  return Direction{signed_direction(assumed.normalized()), false};
}

struct Across {
  Assignment assignment;
  Eigen::Vector3d across;
};

// From a first guess of the across direction: assign, take the lines' direction, make across
// perpendicular to it, and again until the assignment stays.
Across refine_across(const std::vector<Eigen::Vector3d>& p, Eigen::Vector3d u, const SawtoothSpec& g,
                     const GaugeOptions& o) {
  const double tol_mm = o.assign_tolerance_pitch * g.pitch_mm;
  Assignment a = assign_crests(p, u, g, tol_mm);
  for (int iteration = 0; iteration < 10; ++iteration) {
    const auto d = crest_direction(p, a.index, g.crests, u, o);
    if (!d) break;
    const Eigen::Vector3d v = u - u.dot(d->d) * d->d;
    if (v.norm() < 1e-6) break;  // u runs along the crests: no across from here
    u = v.normalized();
    Assignment b = assign_crests(p, u, g, tol_mm);
    const bool same = b.index == a.index;
    a = std::move(b);
    if (same) break;
  }
  return {std::move(a), u};
}

// The across direction and assignment: from either of the points' two principal axes (a gauge is usually
// measured farther across than along, but need not be), the one that assigns more observations, to more
// crests (rows of points along the crests a multiple of the pitch apart must not pass for crests), closer;
// then turned so that the first observation lies in the half of index 0.
Across choose_across(const std::vector<Eigen::Vector3d>& p, const SawtoothSpec& g, const GaugeOptions& o) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& q : p) mean += q;
  mean /= static_cast<double>(p.size());
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& q : p) S += (q - mean) * (q - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(S);
  Across best = refine_across(p, eig.eigenvectors().col(2), g, o);
  Across other = refine_across(p, eig.eigenvectors().col(1), g, o);
  auto rank = [](const Assignment& a) { return std::tuple(a.assigned, crests_seen(a.index), -a.rms_mm); };
  if (rank(other.assignment) > rank(best.assignment)) best = std::move(other);
  const std::vector<int>& index = best.assignment.index;
  const auto first = std::find_if(index.begin(), index.end(), [](int k) { return k >= 0; });
  const int highest = *std::max_element(index.begin(), index.end());
  if (first != index.end() && 2 * *first > highest)
    best = {assign_crests(p, -best.across, g, o.assign_tolerance_pitch * g.pitch_mm), -best.across};
  return best;
}

double across_distance(const Eigen::Vector3d& v, const Eigen::Vector3d& direction) {
  return (v - v.dot(direction) * direction).norm();
}

std::vector<GaugeReport::CrestLine> crest_lines(const std::vector<CrestObservation>& obs,
                                                const std::vector<int>& index,
                                                const Eigen::Vector3d& direction, int crests) {
  std::vector<GaugeReport::CrestLine> lines(crests);
  for (size_t i = 0; i < obs.size(); ++i)
    if (index[i] >= 0) lines[index[i]].points.push_back({static_cast<int>(i), obs[i].id, obs[i].base});
  std::erase_if(lines, [](const GaugeReport::CrestLine& l) { return l.points.empty(); });
  for (GaugeReport::CrestLine& l : lines) {
    l.index = obs.empty() ? 0 : index[l.points.front().observation];
    for (const GaugeReport::Point& q : l.points) l.point += q.base;
    l.point /= static_cast<double>(l.points.size());
    double sum = 0.0;
    for (const GaugeReport::Point& q : l.points)
      sum += std::pow(across_distance(q.base - l.point, direction), 2);
    l.rms_mm = std::sqrt(sum / static_cast<double>(l.points.size()));
  }
  return lines;
}

std::vector<GaugeReport::Round> rounds_of(const std::vector<GaugeReport::CrestLine>& lines) {
  size_t n = 0;
  for (const GaugeReport::CrestLine& l : lines) n = std::max(n, l.points.size());
  std::vector<GaugeReport::Round> rounds(n);
  for (size_t r = 0; r < n; ++r) {
    rounds[r].round = static_cast<int>(r);
    for (const GaugeReport::CrestLine& l : lines)
      if (r < l.points.size()) rounds[r].crests.emplace_back(l.index, l.points[r]);
  }
  return rounds;
}

// EF, CD, AB of the paper's Table 4: 1, 4 and 9 pitches, centred on the 10-crest gauge.
std::vector<GaugeReport::Distance> table4_of(const GaugeReport& r, const SawtoothSpec& g) {
  const int n = g.crests;
  const struct {
    const char* name;
    int from, to;
  } rows[] = {{"EF", n / 2 - 1, n / 2}, {"CD", n / 2 - 3, n / 2 + 1}, {"AB", 0, n - 1}};
  std::vector<GaugeReport::Distance> out;
  for (const auto& row : rows) {
    if (row.from < 0 || row.to >= n || row.from >= row.to) continue;
    GaugeReport::Distance d;
    d.name = row.name, d.from = row.from, d.to = row.to, d.nominal_mm = (row.to - row.from) * g.pitch_mm;
    double sum = 0.0, sum2 = 0.0;
    for (const GaugeReport::Round& round : r.rounds) {
      const Eigen::Vector3d *a = nullptr, *b = nullptr;
      for (const auto& [k, q] : round.crests) {
        if (k == row.from) a = &q.base;
        if (k == row.to) b = &q.base;
      }
      if (!a || !b) continue;
      const double v = across_distance(*b - *a, r.direction);
      d.rounds.push_back({round.round, v});
      sum += v, sum2 += (v - d.nominal_mm) * (v - d.nominal_mm);
    }
    if (!d.rounds.empty()) {
      d.measured_mm = sum / static_cast<double>(d.rounds.size());
      d.rmse_mm = std::sqrt(sum2 / static_cast<double>(d.rounds.size()));
    }
    out.push_back(std::move(d));
  }
  return out;
}

}  // namespace

Result<void> GaugeOptions::validate() const {
  if (!(assign_tolerance_pitch > 0.0 && assign_tolerance_pitch < 0.5))
    return fail(ErrorKind::invalid, "gauge assign_tolerance_pitch must be in (0, 0.5)");
  if (!(min_along_spread_mm > 0.0)) return fail(ErrorKind::invalid, "gauge min_along_spread_mm must be > 0");
  if (!up_base.allFinite() || up_base.norm() < 1e-9)
    return fail(ErrorKind::invalid, "gauge up_base must be a finite, non-zero vector");
  return {};
}

Result<GaugeReport> measure_gauge(const std::vector<CrestObservation>& obs, const SawtoothSpec& g,
                                  const GaugeOptions& options) {
  if (auto ok = options.validate(); !ok) return std::unexpected(ok.error());
  if (!(g.pitch_mm > 0.0) || g.crests < 2)
    return fail(ErrorKind::invalid, "a sawtooth gauge needs pitch_mm > 0 and at least two crests");
  if (obs.size() < 2)
    return fail(ErrorKind::invalid,
                fmt::format("a gauge measurement needs at least two crest observations, got {}", obs.size()));
  std::vector<Eigen::Vector3d> p;
  for (const CrestObservation& o : obs) {
    if (!o.base.allFinite())
      return fail(ErrorKind::invalid, fmt::format("crest observation {}: not a finite point", o.id));
    p.push_back(o.base);
  }
  const Across a = choose_across(p, g, options);
  const std::vector<int>& index = a.assignment.index;
  const auto direction = crest_direction(p, index, g.crests, a.across, options);
  if (!direction)
    return fail(ErrorKind::invalid,
                "the crest lines' direction is unknown: their points do not spread along them, and the "
                "crests run along up_base");
  GaugeReport r;
  r.crests_on_gauge = g.crests;
  r.direction = direction->d;
  r.direction_from_crests = direction->from_crests;
  r.crests = crest_lines(obs, index, r.direction, g.crests);
  if (r.crests.size() < 2)
    return fail(ErrorKind::invalid,
                fmt::format("the observations fall on {} crest(s); a gauge measurement needs "
                            "at least two",
                            r.crests.size()));
  const Eigen::Vector3d span = r.crests.back().point - r.crests.front().point;
  r.across = (span - span.dot(r.direction) * r.direction).normalized();
  double sum2 = 0.0;
  for (size_t i = 0; i < r.crests.size(); ++i)
    for (size_t j = i + 1; j < r.crests.size(); ++j) {
      const GaugeReport::CrestLine &ci = r.crests[i], &cj = r.crests[j];
      const GaugeReport::Spacing s{ci.index, cj.index, (cj.index - ci.index) * g.pitch_mm,
                                   across_distance(cj.point - ci.point, r.direction)};
      sum2 += (s.measured_mm - s.nominal_mm) * (s.measured_mm - s.nominal_mm);
      r.spacings.push_back(s);
    }
  r.rmse_mm = std::sqrt(sum2 / static_cast<double>(r.spacings.size()));
  r.rounds = rounds_of(r.crests);
  r.table4 = table4_of(r, g);
  for (size_t i = 0; i < obs.size(); ++i)
    if (index[i] < 0)
      r.unassigned.push_back({{static_cast<int>(i), obs[i].id, obs[i].base}, a.assignment.why[i]});
  return r;
}

namespace {

nlohmann::json vec3(const Eigen::Vector3d& v) {
  return nlohmann::json::array({v.x(), v.y(), v.z()});
}

// Not measured is null, never a number.
nlohmann::json number(double v) {
  return std::isnan(v) ? nlohmann::json() : nlohmann::json(v);
}

nlohmann::json distance_json(const GaugeReport::Distance& d) {
  nlohmann::json rounds = nlohmann::json::array();
  for (const GaugeReport::RoundValue& v : d.rounds)
    rounds.push_back({{"round", v.round}, {"measured_mm", v.measured_mm}});
  return {{"from", d.from},
          {"to", d.to},
          {"nominal_mm", d.nominal_mm},
          {"measured_mm", number(d.measured_mm)},
          {"rmse_mm", number(d.rmse_mm)},
          {"rounds", rounds}};
}

}  // namespace

nlohmann::json measure_json(const GaugeReport& r) {
  nlohmann::json crests = nlohmann::json::array();
  for (const GaugeReport::CrestLine& l : r.crests) {
    nlohmann::json points = nlohmann::json::array(), ids = nlohmann::json::array();
    for (const GaugeReport::Point& q : l.points) points.push_back(vec3(q.base)), ids.push_back(q.id);
    crests.push_back({{"index", l.index},
                      {"points_base", points},
                      {"ids", ids},
                      {"line", {{"point", vec3(l.point)}, {"direction", vec3(r.direction)}}},
                      {"rms_mm", l.rms_mm}});
  }
  nlohmann::json spacings = nlohmann::json::array();
  for (const GaugeReport::Spacing& s : r.spacings)
    spacings.push_back(
        {{"from", s.from}, {"to", s.to}, {"nominal_mm", s.nominal_mm}, {"measured_mm", s.measured_mm}});
  nlohmann::json table4 = nlohmann::json::object();
  for (const GaugeReport::Distance& d : r.table4) table4[d.name] = distance_json(d);
  nlohmann::json rounds = nlohmann::json::array();
  for (const GaugeReport::Round& round : r.rounds) {
    nlohmann::json members = nlohmann::json::array();
    for (const auto& [k, q] : round.crests)
      members.push_back({{"index", k}, {"id", q.id}, {"point", vec3(q.base)}});
    rounds.push_back({{"round", round.round}, {"crests", members}});
  }
  nlohmann::json unassigned = nlohmann::json::array();
  for (const GaugeReport::Unassigned& u : r.unassigned)
    unassigned.push_back({{"id", u.point.id}, {"point", vec3(u.point.base)}, {"reason", u.reason}});
  return {{"format", kMeasureFormat},
          {"crests", crests},
          {"spacings", spacings},
          {"rmse_mm", number(r.rmse_mm)},
          {"table4", table4},
          {"rounds", rounds},
          {"unassigned", unassigned},
          {"direction", vec3(r.direction)},
          {"direction_from", r.direction_from_crests ? "crests" : "assumed"},
          {"across", vec3(r.across)},
          {"crests_on_gauge", r.crests_on_gauge}};
}

// ---- PLY ----

namespace {

void append_le32(std::string& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

}  // namespace

Result<std::string> ply_file(const std::vector<PlyPoint>& points, const std::vector<std::string>& capture_ids,
                             PlyEncoding encoding) {
  const bool ascii = encoding == PlyEncoding::ascii;
  std::string out =
      fmt::format("ply\nformat {} 1.0\ncomment handeye measure: profile points in the base frame, mm\n",
                  ascii ? "ascii" : "binary_little_endian");
  for (size_t i = 0; i < capture_ids.size(); ++i) {
    const std::string& id = capture_ids[i];
    if (std::any_of(id.begin(), id.end(),
                    [](char ch) { return static_cast<unsigned char>(ch) < 0x20 || ch == 0x7f; }))
      return fail(ErrorKind::invalid, fmt::format("capture {}: its id has a control character", i));
    out += fmt::format("comment capture {} {}\n", i, id);
  }
  out += fmt::format(
      "element vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty int "
      "capture\nend_header\n",
      points.size());
  for (const PlyPoint& q : points) {
    assert(q.capture >= 0 && q.capture < static_cast<int>(capture_ids.size()));
    const Eigen::Vector3f v = q.base.cast<float>();
    if (ascii) {
      out += fmt::format("{} {} {} {}\n", v.x(), v.y(), v.z(), q.capture);
      continue;
    }
    for (int k = 0; k < 3; ++k) append_le32(out, std::bit_cast<std::uint32_t>(v(k)));
    append_le32(out, static_cast<std::uint32_t>(q.capture));
  }
  return out;
}

}  // namespace handeye
