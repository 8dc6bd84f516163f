// The sawtooth gauge (calib/sawtooth): crests of profiles traced by rays over SawtoothSpec::height_at under a
// known sensor-from-gauge pose, the gauge measurement on crest points mapped with a true and a wrong X, the
// PLY writer read back, and `handeye measure` on a rendered gauge.

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <array>
#include <bit>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <random>
#include <sstream>

#include "calib/dataset.hpp"
#include "calib/sawtooth.hpp"
#include "sim/sim_world.hpp"
#include "tests/support/synthetic.hpp"
#include "tests/support/test_paths.hpp"

namespace handeye {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// A sensor pose over the gauge: the point of the surface at (x_W, y_W) is seen at (x_L, 0, standoff), the
// sensor looking down (z_L = -z_W) with x_L across the crests, then turned about z_W, rolled about y_W
// (which tilts the profile in the laser plane) and pitched about x_W.
struct View {
  double x_W = 0.0, y_W = 0.0;
  double x_L = 0.0, standoff_mm = 80.0;
  double turn_deg = 0.0, roll_deg = 0.0, pitch_deg = 0.0;
};

Eigen::Isometry3d T_gauge_sensor(const View& v, const SawtoothSpec& g) {
  Eigen::Matrix3d down;
  down.col(0) = Eigen::Vector3d::UnitX();
  down.col(1) = -Eigen::Vector3d::UnitY();
  down.col(2) = -Eigen::Vector3d::UnitZ();
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(v.turn_deg * kDeg, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(v.roll_deg * kDeg, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(v.pitch_deg * kDeg, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix() *
                            down;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() =
      Eigen::Vector3d(v.x_W, v.y_W, g.height_at(v.x_W)) - R * Eigen::Vector3d(v.x_L, 0, v.standoff_mm);
  return T;
}

// Inside the gauge's solid (a 20 mm base under the valleys).
bool inside(const SawtoothSpec& g, const Eigen::Vector3d& q) {
  return std::abs(q.x()) <= g.half_length_mm() && q.z() < g.height_at(q.x()) && q.z() > -g.height_mm - 20.0;
}

// The laser's profile: rays of the laser fan (from the sensor origin, in y_L = 0) to their first hit on
// the gauge, found by marching and bisection; (x_L, z_L) in ray order, x_L growing.
std::vector<Eigen::Vector2d> traced_profile(const SawtoothSpec& g, const Eigen::Isometry3d& T_gauge_laser,
                                            int rays = 1300, double half_fan_deg = 26.0) {
  std::vector<Eigen::Vector2d> out;
  for (int i = 0; i < rays; ++i) {
    const double a = (-half_fan_deg + 2.0 * half_fan_deg * i / (rays - 1)) * kDeg;
    const Eigen::Vector3d dir(std::sin(a), 0.0, std::cos(a));
    auto hit = [&](double t) { return inside(g, T_gauge_laser * (t * dir)); };
    double t = 30.0;
    while (t < 200.0 && !hit(t)) t += 0.1;
    if (t >= 200.0) continue;
    double lo = t - 0.1, hi = t;
    for (int k = 0; k < 60; ++k) (hit(0.5 * (lo + hi)) ? hi : lo) = 0.5 * (lo + hi);
    out.emplace_back(hi * dir.x(), hi * dir.z());
  }
  return out;
}

// Where the line x_W = x, z_W = z (along y_W) crosses the laser plane: (x_L, z_L).
Eigen::Vector2d line_in_laser_plane(const Eigen::Isometry3d& T_gauge_laser, double x, double z) {
  const Eigen::Isometry3d T_laser_gauge = T_gauge_laser.inverse();
  const Eigen::Vector3d q0 = T_laser_gauge * Eigen::Vector3d(x, 0.0, z);
  const Eigen::Vector3d v = T_laser_gauge.linear() * Eigen::Vector3d::UnitY();
  const Eigen::Vector3d q = q0 - q0.y() / v.y() * v;
  return {q.x(), q.z()};
}

std::vector<Eigen::Vector2d> true_crests(const SawtoothSpec& g, const Eigen::Isometry3d& T) {
  std::vector<Eigen::Vector2d> out;
  for (int k = 0; k < g.crests; ++k) out.push_back(line_in_laser_plane(T, g.crest_x(k), 0.0));
  return out;
}

std::vector<Eigen::Vector2d> true_valleys(const SawtoothSpec& g, const Eigen::Isometry3d& T) {
  std::vector<Eigen::Vector2d> out;
  for (int k = 0; k + 1 < g.crests; ++k)
    out.push_back(line_in_laser_plane(T, g.crest_x(k) + g.pitch_mm / 2.0, -g.height_mm));
  return out;
}

double nearest_distance(const Eigen::Vector2d& p, const std::vector<Eigen::Vector2d>& set) {
  double best = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector2d& q : set) best = std::min(best, (p - q).norm());
  return best;
}

// Noise on both coordinates, a shadowed stretch [gap_from, gap_to] of x_L, and a few stray points.
std::vector<Eigen::Vector2d> spoil(std::vector<Eigen::Vector2d> profile, double noise_mm, std::uint64_t seed,
                                   double gap_from, double gap_to, int strays) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, noise_mm);
  std::erase_if(profile, [&](const Eigen::Vector2d& p) { return p.x() >= gap_from && p.x() <= gap_to; });
  for (Eigen::Vector2d& p : profile) p += Eigen::Vector2d(n(rng), n(rng));
  std::uniform_int_distribution<size_t> pick(0, profile.size() - 1);
  for (int i = 0; i < strays; ++i) profile[pick(rng)].y() += (i % 2 ? -1.0 : 1.0) * 0.8;
  return profile;
}

const SawtoothSpec kGauge{};  // the paper's: pitch 20, 10 crests, 8 mm high

// ---- One profile ----

struct ProfileCase {
  double turn_deg, roll_deg, pitch_deg;
};

TEST(SawtoothProfile, CrestNearestTheMiddleOfTiltedTurnedNoisyProfiles) {
  // Noise 0.02 mm on both coordinates, a 3 mm shadow in the left flank of the aimed crest and four stray
  // points 0.8 mm off. The crest is where two least-squares lines of 100 to 180 points meet: each line is
  // 2 sigma / sqrt(N), some 0.003 mm, uncertain at its end, so the crest some 0.005 mm RMS (0.03 mm at worst
  // in a few hundred draws, a shadowed flank of few points and strays at its end).
  const ProfileCase cases[] = {{0, 0, 0},      {12, 0, 0},    {-12, 0, 0}, {0, 12, 0},
                               {0, -12, 0},    {0, 0, 12},    {0, 0, -12}, {12, 12, 12},
                               {-12, -12, 12}, {8, -12, -12}, {0, 25, 0},  {0, -25, 5}};
  double sum2 = 0.0;
  int n = 0;
  for (const ProfileCase& c : cases) {
    const Eigen::Isometry3d T =
        T_gauge_sensor({kGauge.crest_x(4), 3.0, 0.0, 80.0, c.turn_deg, c.roll_deg, c.pitch_deg}, kGauge);
    const auto traced = traced_profile(kGauge, T);
    const Eigen::Vector2d truth = line_in_laser_plane(T, kGauge.crest_x(4), 0.0);
    for (std::uint64_t seed = 1; seed <= 10; ++seed) {
      SCOPED_TRACE(::testing::Message() << "turn " << c.turn_deg << " roll " << c.roll_deg << " pitch "
                                        << c.pitch_deg << " seed " << seed);
      const CrestMeasurement m = find_crests(spoil(traced, 0.02, seed, -7.0, -4.0, 4), kGauge, {});
      ASSERT_TRUE(m.accepted()) << m.reason;
      const double error = (Eigen::Vector2d(m.p_sensor.x(), m.p_sensor.z()) - truth).norm();
      EXPECT_LT(error, 0.03);
      sum2 += error * error, ++n;
      EXPECT_EQ(m.p_sensor.y(), 0.0);
      const Crest& crest = m.crests[m.nearest];
      EXPECT_LT(crest.left_rms_mm, 0.03);
      EXPECT_LT(crest.right_rms_mm, 0.03);
      // The profile spans some 80 mm: three or four crests, each where a true one is, none at a valley.
      EXPECT_GE(m.crests.size(), 3u);
      for (const Crest& k : m.crests) {
        EXPECT_LT(nearest_distance(k.point, true_crests(kGauge, T)), 0.05) << k.point.transpose();
        EXPECT_GT(nearest_distance(k.point, true_valleys(kGauge, T)), 5.0) << k.point.transpose();
      }
    }
  }
  EXPECT_LT(std::sqrt(sum2 / n), 0.01);
}

TEST(SawtoothProfile, ShadowedFlankIsOneFlank) {
  // The shadow cuts the aimed crest's left flank in two; stray points cut its right flank: each is still one
  // flank, as many flanks as the noise-free profile has.
  const Eigen::Isometry3d T = T_gauge_sensor({kGauge.crest_x(5), -4.0, 0.0, 80.0, 5.0, 10.0, -6.0}, kGauge);
  const auto clean = traced_profile(kGauge, T);
  const CrestMeasurement reference = find_crests(clean, kGauge, {});
  const CrestMeasurement m = find_crests(spoil(clean, 0.02, 7, -7.0, -4.0, 6), kGauge, {});
  ASSERT_TRUE(m.accepted()) << m.reason;
  EXPECT_EQ(m.flanks.size(), reference.flanks.size());
  EXPECT_EQ(m.crests.size(), reference.crests.size());
  const Crest& c = m.crests[m.nearest];
  EXPECT_LT(m.profile[m.flanks[c.left].first].x(), -7.0);  // the left flank reaches past the shadow
  // Noise-free, the crest is exact but for the bisection's and the lines' rounding.
  EXPECT_LT(
      (reference.crests[reference.nearest].point - line_in_laser_plane(T, kGauge.crest_x(5), 0.0)).norm(),
      1e-6);
}

TEST(SawtoothProfile, ValleyAimedAtIsNoCrest) {
  // A pose aimed at a valley: the profile's middle is a corner too, concave; the nearest crests lie a half
  // pitch away, beyond max_offset_mm.
  for (double roll : {-12.0, 0.0, 12.0}) {
    const Eigen::Isometry3d T =
        T_gauge_sensor({kGauge.crest_x(4) + kGauge.pitch_mm / 2.0, 0.0, 0.0, 80.0, 4.0, roll, 3.0}, kGauge);
    const CrestMeasurement m =
        find_crests(spoil(traced_profile(kGauge, T), 0.02, 11, 100, 100, 0), kGauge, {});
    EXPECT_EQ(m.rejection, CrestRejection::no_crest) << roll;
    EXPECT_NE(m.reason.find("no crest within"), std::string::npos) << m.reason;
    EXPECT_FALSE(m.crests.empty());
    for (const Crest& k : m.crests) {
      EXPECT_LT(nearest_distance(k.point, true_crests(kGauge, T)), 0.05) << roll;
      EXPECT_GT(std::abs(k.point.x()), 8.0) << roll;
    }
  }
}

TEST(SawtoothProfile, Rejections) {
  const Eigen::Isometry3d T = T_gauge_sensor({kGauge.crest_x(3), 0.0}, kGauge);
  const auto profile = spoil(traced_profile(kGauge, T), 0.02, 3, 100, 100, 0);
  // Too few points.
  const std::vector<Eigen::Vector2d> few(profile.begin(), profile.begin() + 30);
  EXPECT_EQ(find_crests(few, kGauge, {}).rejection, CrestRejection::few_points);
  EXPECT_EQ(find_crests({}, kGauge, {}).rejection, CrestRejection::few_points);
  // Flanks that fit worse than the limit (0.02 mm noise against a 0.01 mm limit).
  CrestOptions strict;
  strict.max_flank_rms_mm = 0.01;
  const CrestMeasurement poor = find_crests(profile, kGauge, strict);
  EXPECT_EQ(poor.rejection, CrestRejection::poor_flank_fit);
  EXPECT_TRUE(poor.p_sensor.array().isNaN().all());
  // The aimed crest shadowed on both sides: its neighbours are found, it is not.
  const auto shadowed = spoil(traced_profile(kGauge, T), 0.02, 3, -9.0, 9.0, 0);
  const CrestMeasurement none = find_crests(shadowed, kGauge, {});
  EXPECT_EQ(none.rejection, CrestRejection::no_crest);
  EXPECT_GE(none.crests.size(), 2u);
  // A plane is no gauge.
  std::vector<Eigen::Vector2d> plane;
  for (int i = 0; i < 500; ++i) plane.emplace_back(-40.0 + 0.16 * i, 80.0 + 0.1 * i * 0.16);
  EXPECT_EQ(find_crests(plane, kGauge, {}).rejection, CrestRejection::no_crest);
}

TEST(SawtoothProfile, OptionsValidate) {
  EXPECT_TRUE(SawtoothOptions{}.validate());
  CrestOptions o;
  o.split_tolerance_mm = 0.0;
  EXPECT_FALSE(o.validate());
  o = {};
  o.min_flank_points = 2;
  EXPECT_FALSE(o.validate());
  o = {};
  o.corner_trim_mm = -1.0;
  EXPECT_FALSE(o.validate());
}

// ---- The image step ----

// The laser-on image of a profile: per column a Gaussian stripe (sigma 1.5 px) at the row where the
// profile's points project.
cv::Mat stripe_image(const SensorModel& sensor, const std::vector<Eigen::Vector2d>& profile) {
  cv::Mat img(sensor.image_height, sensor.image_width, CV_8UC1, cv::Scalar(12));
  std::vector<Eigen::Vector2d> px;
  for (const Eigen::Vector2d& p : profile)
    if (const auto q = sensor.pixel_of(Eigen::Vector3d(p.x(), 0.0, p.y()))) px.push_back(*q);
  std::vector<bool> drawn(img.cols, false);
  for (size_t i = 0; i + 1 < px.size(); ++i) {
    const double u0 = px[i].x(), u1 = px[i + 1].x();
    for (int c = static_cast<int>(std::ceil(std::min(u0, u1))); c <= std::floor(std::max(u0, u1)); ++c) {
      if (c < 0 || c >= img.cols || drawn[c] || u0 == u1) continue;
      drawn[c] = true;
      const double v = px[i].y() + (c - u0) / (u1 - u0) * (px[i + 1].y() - px[i].y());
      for (int r = std::max(0, static_cast<int>(v) - 8); r < std::min(img.rows, static_cast<int>(v) + 9); ++r)
        img.at<uint8_t>(r, c) =
            cv::saturate_cast<uint8_t>(12.0 + 200.0 * std::exp(-0.5 * std::pow((r - v) / 1.5, 2)));
    }
  }
  return img;
}

TEST(SawtoothPipeline, CrestFromTheStripeInTheImage) {
  const SensorModel sensor = default_sim_world().sensor;
  const SawtoothPipeline pipeline(sensor, kGauge, {});
  for (double roll : {-12.0, 0.0, 12.0}) {
    const Eigen::Isometry3d T = T_gauge_sensor({kGauge.crest_x(6), 5.0, 0.0, 80.0, 6.0, roll, -5.0}, kGauge);
    const cv::Mat img = stripe_image(sensor, traced_profile(kGauge, T, 6000));
    const CrestMeasurement m = pipeline.measure(img);
    ASSERT_TRUE(m.accepted()) << roll << ": " << m.reason;
    EXPECT_GT(m.profile.size(), 900u);
    EXPECT_LT(m.profile.front().x(), m.profile.back().x());
    const Eigen::Vector2d truth = line_in_laser_plane(T, kGauge.crest_x(6), 0.0);
    EXPECT_LT((Eigen::Vector2d(m.p_sensor.x(), m.p_sensor.z()) - truth).norm(), 0.03) << roll;
  }
  // Wrong images are rejections, not crashes.
  EXPECT_EQ(pipeline.measure(cv::Mat()).rejection, CrestRejection::bad_image);
  EXPECT_EQ(pipeline.measure(cv::Mat(10, 10, CV_8UC1, cv::Scalar(0))).rejection, CrestRejection::bad_image);
  const CrestMeasurement dark =
      pipeline.measure(cv::Mat(sensor.image_height, sensor.image_width, CV_8UC1, cv::Scalar(0)));
  EXPECT_EQ(dark.rejection, CrestRejection::few_points);
}

// ---- The gauge measurement ----

// The gauge on the table: turned 17 deg about z, slightly tilted, 400 mm out.
Eigen::Isometry3d base_gauge() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(17.0 * kDeg, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(1.5 * kDeg, Eigen::Vector3d(1, 1, 0).normalized()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(210.0, 385.0, 92.0);
  return T;
}

// The measurement plan's shape: round r holds one pose per crest, in crest order, each aiming its crest
// near x_L = 0 from a pose turned, rolled and pitched by up to 12 deg.
struct GaugeCapture {
  Eigen::Isometry3d T_base_flange;
  Eigen::Vector3d p_sensor;  // the crest, as the sensor sees it
  int crest;
};

// along_mm: how far along its crest (y_W) a pose may aim; 0: every pose at the crest's middle.
std::vector<GaugeCapture> gauge_captures(const Eigen::Isometry3d& X, int rounds, std::uint64_t seed,
                                         double along_mm = 20.0) {
  std::mt19937_64 rng(seed);
  auto u = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
  std::vector<GaugeCapture> out;
  for (int r = 0; r < rounds; ++r)
    for (int k = 0; k < kGauge.crests; ++k) {
      const View v{kGauge.crest_x(k), along_mm * u(-1, 1), u(-2, 2),  u(75, 85),
                   u(-12, 12),        u(-12, 12),          u(-12, 12)};
      const Eigen::Isometry3d T_base_sensor = base_gauge() * T_gauge_sensor(v, kGauge);
      out.push_back({T_base_sensor * X.inverse(), Eigen::Vector3d(v.x_L, 0.0, v.standoff_mm), k});
    }
  return out;
}

std::vector<CrestObservation> observe(const std::vector<GaugeCapture>& captures, const Eigen::Isometry3d& X) {
  std::vector<CrestObservation> out;
  for (size_t i = 0; i < captures.size(); ++i)
    out.push_back({fmt::format("{:04}", i + 1), captures[i].T_base_flange * X * captures[i].p_sensor});
  return out;
}

TEST(SawtoothGauge, TrueXGivesExactSpacingsAndAWrongOneDoesNot) {
  const Eigen::Isometry3d X = testing::reference_T_flange_sensor();
  const auto captures = gauge_captures(X, 4, 5);
  const auto report = measure_gauge(observe(captures, X), kGauge);
  ASSERT_TRUE(report) << report.error().message;
  ASSERT_EQ(report->crests.size(), 10u);
  EXPECT_TRUE(report->unassigned.empty());
  // The plan's first pose aims crest 0: the indices are the gauge's own.
  for (const GaugeReport::CrestLine& l : report->crests)
    for (const GaugeReport::Point& p : l.points) EXPECT_EQ(captures[p.observation].crest, l.index);
  EXPECT_NEAR(std::abs(report->direction.dot(base_gauge().linear() * Eigen::Vector3d::UnitY())), 1.0, 1e-12);
  EXPECT_NEAR(report->across.dot(base_gauge().linear() * Eigen::Vector3d::UnitX()), 1.0, 1e-12);
  ASSERT_EQ(report->spacings.size(), 45u);
  for (const GaugeReport::Spacing& s : report->spacings) EXPECT_NEAR(s.measured_mm, s.nominal_mm, 1e-9);
  EXPECT_LT(report->rmse_mm, 1e-9);
  ASSERT_EQ(report->rounds.size(), 4u);
  ASSERT_EQ(report->table4.size(), 3u);
  const double nominal[] = {20.0, 80.0, 180.0};
  for (int i = 0; i < 3; ++i) {
    const GaugeReport::Distance& d = report->table4[i];
    EXPECT_EQ(d.name, (std::array{"EF", "CD", "AB"})[i]);
    EXPECT_DOUBLE_EQ(d.nominal_mm, nominal[i]);
    EXPECT_EQ(d.rounds.size(), 4u);
    EXPECT_NEAR(d.measured_mm, nominal[i], 1e-9);
    EXPECT_LT(d.rmse_mm, 1e-9);
  }

  EXPECT_TRUE(report->direction_from_crests);

  // X off by 0.5 deg (turned about the flange's origin): a crest's points, seen from differently turned
  // poses, scatter and the lines shift.
  const Eigen::Isometry3d wrong = Eigen::AngleAxisd(0.5 * kDeg, Eigen::Vector3d(1, 2, 0).normalized()) * X;
  const auto off = measure_gauge(observe(captures, wrong), kGauge);
  ASSERT_TRUE(off) << off.error().message;
  EXPECT_EQ(off->crests.size(), 10u);
  // (Seed 5: the lines' spacings 0.08 mm RMS off, a round's EF 0.3 mm, a crest's points 0.25 to 0.5 mm
  // RMS about their line; with the true X all below 1e-9.)
  EXPECT_GT(off->rmse_mm, 0.03);
  double scatter = 0.0;
  for (const GaugeReport::CrestLine& l : off->crests) scatter = std::max(scatter, l.rms_mm);
  EXPECT_GT(scatter, 0.2);
  EXPECT_GT(off->table4[0].rmse_mm, 0.1);
  // All poses in one orientation (no turn, no tilt): every point moves alike and X is not tested at all.
  std::vector<CrestObservation> level;
  for (int k = 0; k < kGauge.crests; ++k)
    for (double y : {-15.0, 15.0}) {
      const Eigen::Isometry3d T_base_flange =
          base_gauge() * T_gauge_sensor({kGauge.crest_x(k), y}, kGauge) * X.inverse();
      level.push_back({"l", T_base_flange * wrong * Eigen::Vector3d(0, 0, 80)});
    }
  const auto blind = measure_gauge(level, kGauge);
  ASSERT_TRUE(blind);
  EXPECT_LT(blind->rmse_mm, 1e-9);
}

TEST(SawtoothGauge, PosesAimedAtEachCrestsMiddle) {
  // A plan that aims every pose of a crest at one spot: its points do not spread along it, and the lines'
  // direction is assumed (up x across). With the true X the spacings are still exact (the spots lie on
  // one line across the gauge); with a wrong X they move.
  const Eigen::Isometry3d X = testing::reference_T_flange_sensor();
  const auto captures = gauge_captures(X, 3, 17, 0.0);
  const auto report = measure_gauge(observe(captures, X), kGauge);
  ASSERT_TRUE(report) << report.error().message;
  EXPECT_FALSE(report->direction_from_crests);
  EXPECT_EQ(report->crests.size(), 10u);
  EXPECT_LT(report->rmse_mm, 1e-9);
  for (const GaugeReport::Distance& d : report->table4) EXPECT_LT(d.rmse_mm, 1e-9) << d.name;
  const Eigen::Isometry3d wrong = Eigen::AngleAxisd(0.5 * kDeg, Eigen::Vector3d(1, 2, 0).normalized()) * X;
  const auto off = measure_gauge(observe(captures, wrong), kGauge);
  ASSERT_TRUE(off) << off.error().message;
  EXPECT_EQ(off->crests.size(), 10u);
  EXPECT_GT(off->rmse_mm, 0.1);  // (seed 17: 0.21 mm; a round's EF, CD and AB about 0.3 mm)
  for (const GaugeReport::Distance& d : off->table4) EXPECT_GT(d.rmse_mm, 0.1) << d.name;
}

// Points on the gauge's crests in the base frame: crest k at y_W = y, moved across by dx.
Eigen::Vector3d on_crest(int k, double y, double dx = 0.0) {
  return base_gauge() * Eigen::Vector3d(kGauge.crest_x(k) + dx, y, 0.0);
}

TEST(SawtoothGauge, Table4ByHand) {
  // Two rounds, round 0 at y_W = -30, round 1 at +30. Round 1's crest 5 lies 0.1 mm across towards crest 9,
  // round 0's crest 9 lies 0.3 mm farther out: EF (4-5) is 20.0 and 20.1, AB (0-9) 180.3 and 180.0, CD (2-6)
  // 80 twice. The lines of crests 5 and 9 run through their centroids, 0.05 and 0.15 mm out: of the 45
  // spacings 8 are 0.05 off, 8 are 0.15 off and (5, 9) 0.1 off: rmse = sqrt((8 * 0.05^2 + 8 * 0.15^2 +
  // 0.1^2) / 45). (Exact but for the common direction's tilt of ~3e-4 rad, a second-order 1e-5 mm.)
  std::vector<CrestObservation> obs;
  for (int r = 0; r < 2; ++r)
    for (int k = 0; k < 10; ++k) {
      const double dx = (r == 1 && k == 5) ? 0.1 : (r == 0 && k == 9) ? 0.3 : 0.0;
      obs.push_back({fmt::format("r{}c{}", r, k), on_crest(k, r == 0 ? -30.0 : 30.0, dx)});
    }
  const auto report = measure_gauge(obs, kGauge);
  ASSERT_TRUE(report) << report.error().message;
  const GaugeReport::Distance &EF = report->table4[0], &CD = report->table4[1], &AB = report->table4[2];
  EXPECT_EQ(EF.from, 4);
  EXPECT_EQ(EF.to, 5);
  EXPECT_EQ(CD.from, 2);
  EXPECT_EQ(CD.to, 6);
  EXPECT_EQ(AB.from, 0);
  EXPECT_EQ(AB.to, 9);
  constexpr double tol = 1e-4;
  ASSERT_EQ(EF.rounds.size(), 2u);
  EXPECT_NEAR(EF.rounds[0].measured_mm, 20.0, tol);
  EXPECT_NEAR(EF.rounds[1].measured_mm, 20.1, tol);
  EXPECT_NEAR(EF.measured_mm, 20.05, tol);
  EXPECT_NEAR(EF.rmse_mm, std::sqrt(0.01 / 2), tol);
  EXPECT_NEAR(CD.measured_mm, 80.0, tol);
  EXPECT_NEAR(CD.rmse_mm, 0.0, tol);
  EXPECT_NEAR(AB.rounds[0].measured_mm, 180.3, tol);
  EXPECT_NEAR(AB.rounds[1].measured_mm, 180.0, tol);
  EXPECT_NEAR(AB.measured_mm, 180.15, tol);
  EXPECT_NEAR(AB.rmse_mm, std::sqrt(0.09 / 2), tol);
  auto spacing = [&](int from, int to) {
    for (const GaugeReport::Spacing& s : report->spacings)
      if (s.from == from && s.to == to) return s.measured_mm;
    return std::numeric_limits<double>::quiet_NaN();
  };
  EXPECT_NEAR(spacing(4, 5), 20.05, tol);
  EXPECT_NEAR(spacing(5, 6), 19.95, tol);
  EXPECT_NEAR(spacing(5, 9), 80.1, tol);
  EXPECT_NEAR(spacing(0, 9), 180.15, tol);
  EXPECT_NEAR(spacing(0, 1), 20.0, tol);
  EXPECT_NEAR(report->rmse_mm, std::sqrt((8 * 0.0025 + 8 * 0.0225 + 0.01) / 45), tol);
  // Crest 5's two points lie 0.05 mm either side of its centroid across, and the common direction's tilt
  // (the mean of the crests' slopes, (0.1 - 0.3) / 60 / 10) adds 30 * 0.2 / 600 = 0.01 mm.
  EXPECT_NEAR(report->crests[5].rms_mm, 0.06, tol);
}

TEST(SawtoothGauge, ObservationsOffTheCrestsAreUnassigned) {
  std::vector<CrestObservation> obs;
  for (int k = 0; k < 10; ++k)
    for (double y : {-10.0, 12.0}) obs.push_back({fmt::format("c{}", k), on_crest(k, y)});
  obs.push_back({"between", on_crest(3, 0.0, 0.4 * kGauge.pitch_mm)});  // between crests 3 and 4
  obs.push_back({"beyond", on_crest(9, 0.0, 2.0 * kGauge.pitch_mm)});   // on the comb, off the gauge
  const auto report = measure_gauge(obs, kGauge);
  ASSERT_TRUE(report) << report.error().message;
  ASSERT_EQ(report->unassigned.size(), 2u);
  EXPECT_EQ(report->unassigned[0].point.id, "between");
  EXPECT_NE(report->unassigned[0].reason.find("8.00 mm across"), std::string::npos)
      << report->unassigned[0].reason;
  EXPECT_EQ(report->unassigned[1].point.id, "beyond");
  EXPECT_NE(report->unassigned[1].reason.find("beyond the gauge"), std::string::npos)
      << report->unassigned[1].reason;
  EXPECT_EQ(report->crests.size(), 10u);
  EXPECT_LT(report->rmse_mm, 1e-9);  // the unassigned are not used
  const nlohmann::json doc = measure_json(*report);
  ASSERT_EQ(doc["unassigned"].size(), 2u);
  EXPECT_EQ(doc["unassigned"][1]["id"], "beyond");
}

TEST(SawtoothGauge, EitherEndMayBeZero) {
  // The plan ran from the other end: its first observation is on true crest 9, which becomes index 0.
  std::vector<CrestObservation> obs;
  for (double y : {-10.0, 12.0})
    for (int k = 9; k >= 0; --k) obs.push_back({fmt::format("c{}", k), on_crest(k, y)});
  const auto report = measure_gauge(obs, kGauge);
  ASSERT_TRUE(report) << report.error().message;
  for (const GaugeReport::CrestLine& l : report->crests)
    for (const GaugeReport::Point& p : l.points) EXPECT_EQ(p.id, fmt::format("c{}", 9 - l.index));
  EXPECT_NEAR(report->across.dot(base_gauge().linear() * Eigen::Vector3d::UnitX()), -1.0, 1e-12);
  // Only some crests observed: the indices start at the lowest seen, and AB (0-9) is not measured.
  std::vector<CrestObservation> part;
  for (double y : {-10.0, 12.0})
    for (int k = 2; k <= 7; ++k) part.push_back({"p", on_crest(k, y)});
  const auto partial = measure_gauge(part, kGauge);
  ASSERT_TRUE(partial) << partial.error().message;
  EXPECT_EQ(partial->crests.front().index, 0);
  EXPECT_EQ(partial->crests.back().index, 5);
  EXPECT_EQ(partial->spacings.size(), 15u);
  ASSERT_EQ(partial->table4.size(), 3u);
  EXPECT_TRUE(std::isnan(partial->table4[2].measured_mm));
  EXPECT_TRUE(partial->table4[2].rounds.empty());
  EXPECT_TRUE(measure_json(*partial)["table4"]["AB"]["measured_mm"].is_null());
}

TEST(SawtoothGauge, Errors) {
  EXPECT_FALSE(measure_gauge({}, kGauge));
  EXPECT_FALSE(measure_gauge({{"a", on_crest(0, 0.0)}}, kGauge));
  // All on one crest.
  const auto one = measure_gauge({{"a", on_crest(2, -5.0)}, {"b", on_crest(2, 5.0)}}, kGauge);
  ASSERT_FALSE(one);
  EXPECT_EQ(one.error().kind, ErrorKind::invalid);
  // One point per crest and up_base along the gauge: the lines' direction is unknown.
  std::vector<CrestObservation> single;
  for (int k = 0; k < 10; ++k) single.push_back({"s", on_crest(k, 0.0)});
  GaugeOptions sideways;
  sideways.up_base = base_gauge().linear() * Eigen::Vector3d::UnitX();
  const auto undirected = measure_gauge(single, kGauge, sideways);
  ASSERT_FALSE(undirected);
  EXPECT_NE(undirected.error().message.find("direction"), std::string::npos) << undirected.error().message;
  EXPECT_TRUE(measure_gauge(single, kGauge));  // with up_base +z it is assumed
  // Not a point.
  single[3].base.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(measure_gauge(single, kGauge));
  GaugeOptions o;
  o.assign_tolerance_pitch = 0.6;
  EXPECT_FALSE(measure_gauge(
      observe(gauge_captures(Eigen::Isometry3d::Identity(), 1, 1), Eigen::Isometry3d::Identity()), kGauge,
      o));
}

TEST(SawtoothGauge, JsonHasTheFormatOfDesign10) {
  const Eigen::Isometry3d X = testing::reference_T_flange_sensor();
  const auto report = measure_gauge(observe(gauge_captures(X, 2, 9), X), kGauge);
  ASSERT_TRUE(report);
  const nlohmann::json doc = nlohmann::json::parse(measure_json(*report).dump());
  EXPECT_EQ(doc["format"], "handeye-measure/1");
  ASSERT_EQ(doc["crests"].size(), 10u);
  const nlohmann::json& c = doc["crests"][3];
  EXPECT_EQ(c["index"], 3);
  EXPECT_EQ(c["points_base"].size(), 2u);
  EXPECT_EQ(c["points_base"][0].size(), 3u);
  EXPECT_EQ(c["line"]["point"].size(), 3u);
  EXPECT_EQ(c["line"]["direction"].size(), 3u);
  EXPECT_EQ(doc["spacings"].size(), 45u);
  EXPECT_EQ(doc["spacings"][0]["from"], 0);
  EXPECT_EQ(doc["spacings"][0]["to"], 1);
  EXPECT_DOUBLE_EQ(doc["spacings"][0]["nominal_mm"].get<double>(), 20.0);
  EXPECT_TRUE(doc["spacings"][0]["measured_mm"].is_number());
  EXPECT_TRUE(doc["rmse_mm"].is_number());
  for (const char* name : {"EF", "CD", "AB"}) {
    const nlohmann::json& d = doc["table4"][name];
    EXPECT_TRUE(d["nominal_mm"].is_number()) << name;
    EXPECT_TRUE(d["measured_mm"].is_number()) << name;
    EXPECT_TRUE(d["rmse_mm"].is_number()) << name;
    EXPECT_EQ(d["rounds"].size(), 2u) << name;
  }
  EXPECT_DOUBLE_EQ(doc["table4"]["CD"]["nominal_mm"].get<double>(), 80.0);
  EXPECT_EQ(doc["rounds"].size(), 2u);
  EXPECT_EQ(doc["rounds"][1]["crests"].size(), 10u);
  EXPECT_EQ(doc["rounds"][1]["crests"][0]["id"], "0011");
  EXPECT_TRUE(doc["unassigned"].empty());
}

// ---- PLY ----

const std::vector<PlyPoint> kPlyPoints{
    {{1.5, -2.25, 300.125}, 0}, {{-100.0, 0.001, 1e4}, 1}, {{3.0, 4.0, 5.0}, 1}};
const std::vector<std::string> kPlyIds{"0001", "capture two"};

std::string header(std::string_view format) {
  return fmt::format(
      "ply\nformat {} 1.0\ncomment handeye measure: profile points in the base frame, mm\n"
      "comment capture 0 0001\ncomment capture 1 capture two\nelement vertex 3\nproperty float x\n"
      "property float y\nproperty float z\nproperty int capture\nend_header\n",
      format);
}

TEST(SawtoothPly, Ascii) {
  const auto bytes = ply_file(kPlyPoints, kPlyIds, PlyEncoding::ascii);
  ASSERT_TRUE(bytes) << bytes.error().message;
  const std::string head = header("ascii");
  ASSERT_EQ(bytes->substr(0, head.size()), head);
  std::istringstream body(bytes->substr(head.size()));
  for (const PlyPoint& p : kPlyPoints) {
    float x, y, z;
    int capture;
    ASSERT_TRUE(body >> x >> y >> z >> capture);
    EXPECT_EQ(x, static_cast<float>(p.base.x()));
    EXPECT_EQ(y, static_cast<float>(p.base.y()));
    EXPECT_EQ(z, static_cast<float>(p.base.z()));
    EXPECT_EQ(capture, p.capture);
  }
  std::string rest;
  EXPECT_FALSE(body >> rest);
}

TEST(SawtoothPly, BinaryLittleEndian) {
  const auto bytes = ply_file(kPlyPoints, kPlyIds, PlyEncoding::binary_little_endian);
  ASSERT_TRUE(bytes) << bytes.error().message;
  const std::string head = header("binary_little_endian");
  ASSERT_EQ(bytes->substr(0, head.size()), head);
  ASSERT_EQ(bytes->size(), head.size() + 3 * 16);
  auto le32 = [&](size_t at) {
    std::uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= std::uint32_t(static_cast<unsigned char>((*bytes)[at + i])) << (8 * i);
    return v;
  };
  for (size_t i = 0; i < kPlyPoints.size(); ++i) {
    const size_t at = head.size() + 16 * i;
    for (int k = 0; k < 3; ++k)
      EXPECT_EQ(std::bit_cast<float>(le32(at + 4 * k)), static_cast<float>(kPlyPoints[i].base(k))) << i << k;
    EXPECT_EQ(static_cast<int>(le32(at + 12)), kPlyPoints[i].capture);
  }
  // No points: a header alone.
  const auto empty = ply_file({}, {}, PlyEncoding::binary_little_endian);
  ASSERT_TRUE(empty);
  EXPECT_NE(empty->find("element vertex 0\n"), std::string::npos);
  EXPECT_EQ(empty->substr(empty->size() - 11), "end_header\n");
}

TEST(SawtoothPly, IdThatWouldBreakTheHeader) {
  const auto bytes = ply_file(kPlyPoints, {"0001", "two\nend_header"}, PlyEncoding::ascii);
  ASSERT_FALSE(bytes);
  EXPECT_EQ(bytes.error().kind, ErrorKind::invalid);
}

// ---- handeye measure, end to end on a rendered gauge ----

namespace fs = std::filesystem;

int run_handeye(const std::string& args) {
  const int status = std::system((testing::kBin + "/handeye " + args).c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

nlohmann::json read_json(const fs::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

std::string read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

class SawtoothCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("handeye_sawtooth_" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    // Two rounds of one pose per crest. The robot's noise is a quarter of the renderer's default (0.005 mm,
    // 0.001 deg): what is measured is X, and a round's crest then scatters 0.01 mm, not 0.04. The arm is
    // ideal: its kinematic error (DESIGN.md 13) would put the spacings 0.1 mm off, whatever X is.
    rendered_ = run_handeye(
                    "render --ideal-arm --target sawtooth --poses 20 --seed 3 --robot-noise-mm 0.005 "
                    "--robot-noise-deg "
                    "0.001 --out " +
                    dir_->string() + " > /dev/null") == 0;
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  static fs::path* dir_;
  static bool rendered_;
};

fs::path* SawtoothCli::dir_ = nullptr;
bool SawtoothCli::rendered_ = false;

TEST_F(SawtoothCli, MeasuresTheGaugeWithTheTrueXAndSeesAWrongOne) {
  ASSERT_TRUE(rendered_);
  const fs::path json = *dir_ / "measure.json", ply = *dir_ / "cloud.ply";
  ASSERT_EQ(run_handeye("measure " + dir_->string() + " --result " + (*dir_ / "truth.json").string() +
                        " -q --json " + json.string() + " --ply " + ply.string()),
            0);
  const nlohmann::json doc = read_json(json);
  EXPECT_EQ(doc["format"], "handeye-measure/1");
  ASSERT_EQ(doc["captures"].size(), 20u);
  size_t points = 0;
  for (const nlohmann::json& c : doc["captures"]) {
    EXPECT_TRUE(c["used"].get<bool>()) << c["id"] << ": " << c["reason"];
    points += c["profile_points"].get<size_t>();
  }
  EXPECT_EQ(doc["crests"].size(), 10u);
  EXPECT_TRUE(doc["unassigned"].empty());
  // The robot's noise (0.005 mm and 0.001 deg at some 400 mm: 0.01 mm) is all there is (seed 3: spacings
  // 0.011 mm RMS, EF, CD and AB within 0.015 mm).
  EXPECT_LT(doc["rmse_mm"].get<double>(), 0.04);
  for (const char* name : {"EF", "CD", "AB"}) {
    const nlohmann::json& d = doc["table4"][name];
    EXPECT_NEAR(d["measured_mm"].get<double>(), d["nominal_mm"].get<double>(), 0.05) << name;
    EXPECT_EQ(d["rounds"].size(), 2u) << name;
  }
  // Issue 12's targets, against the renderer's truth: the crest points within 0.04 mm (median) of the
  // true crest lines (crest k: x_W = crest_x(k), z_W = 0 of T_base_gauge; index 0 is the plan's first
  // crest), every 1-, 4- and 9-pitch spacing within 0.1 mm.
  const nlohmann::json truth_doc = read_json(*dir_ / "truth.json");
  Eigen::Matrix4d G;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) G(r, c) = truth_doc["T_base_gauge"][r][c];
  const Eigen::Isometry3d T_gauge_base = Eigen::Isometry3d(G).inverse();
  const SawtoothSpec gauge;
  std::vector<double> off_line;
  for (const nlohmann::json& crest : doc["crests"]) {
    const int k = crest["index"];
    for (const nlohmann::json& q : crest["points_base"]) {
      const Eigen::Vector3d w = T_gauge_base * Eigen::Vector3d(q[0], q[1], q[2]);
      off_line.push_back(std::hypot(w.x() - gauge.crest_x(k), w.z()));
    }
  }
  ASSERT_EQ(off_line.size(), 20u);
  std::nth_element(off_line.begin(), off_line.begin() + 10, off_line.end());
  EXPECT_LT(off_line[10], 0.04);
  int checked = 0;
  for (const nlohmann::json& d : doc["spacings"]) {
    const int pitches = d["to"].get<int>() - d["from"].get<int>();
    if (pitches != 1 && pitches != 4 && pitches != 9) continue;
    ++checked;
    EXPECT_NEAR(d["measured_mm"].get<double>(), d["nominal_mm"].get<double>(), 0.1) << d.dump();
  }
  EXPECT_EQ(checked, 9 + 6 + 1);

  // Every profile point in the cloud, 16 bytes each after the header.
  const std::string bytes = read_bytes(ply);
  const size_t end = bytes.find("end_header\n");
  ASSERT_NE(end, std::string::npos);
  EXPECT_NE(bytes.find(fmt::format("element vertex {}\n", points)), std::string::npos);
  EXPECT_NE(bytes.find("comment capture 19 0020\n"), std::string::npos);
  EXPECT_EQ(bytes.size(), end + 11 + 16 * points);

  // X turned by 0.5 deg about the flange: the crests' points scatter and the spacings move.
  const nlohmann::json truth = read_json(*dir_ / "truth.json");
  Eigen::Matrix4d X;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) X(r, c) = truth["T_flange_sensor"][r][c];
  Eigen::Isometry3d wrong(X);
  wrong = Eigen::AngleAxisd(0.5 * kDeg, Eigen::Vector3d(1, 2, 0).normalized()) * wrong;
  nlohmann::json result = {{"T_flange_sensor", nlohmann::json::array()}};
  for (int r = 0; r < 4; ++r)
    result["T_flange_sensor"].push_back({wrong(r, 0), wrong(r, 1), wrong(r, 2), wrong(r, 3)});
  std::ofstream(*dir_ / "wrong.json") << result.dump();
  ASSERT_EQ(run_handeye("measure " + dir_->string() + " --result " + (*dir_ / "wrong.json").string() +
                        " -q --json " + json.string()),
            0);
  EXPECT_GT(read_json(json)["rmse_mm"].get<double>(), 0.15);  // (0.29 mm)
}

TEST(SawtoothCliErrors, RefusesADatasetOfAnotherTarget) {
  // A circle dataset (no images needed: it is refused before any is read).
  const fs::path dir = fs::temp_directory_path() / ("handeye_sawtooth_circle_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  Dataset index;
  index.captures.push_back({"0001", EpsonPose{}, "images/0001-on.png", "images/0001-off.png"});
  std::ofstream(dir / "dataset.json") << dataset_json(index);
  std::ofstream(dir / "sensor.yaml") << default_sim_world().sensor.to_yaml();
  const nlohmann::json result = {
      {"T_flange_sensor", {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}}}};
  std::ofstream(dir / "result.json") << result.dump();
  const fs::path err = dir / "err.txt";
  EXPECT_EQ(run_handeye("measure " + dir.string() + " --result " + (dir / "result.json").string() + " 2> " +
                        err.string()),
            1);
  EXPECT_NE(read_bytes(err).find("the target is a circle, not a sawtooth gauge"), std::string::npos)
      << read_bytes(err);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace handeye
