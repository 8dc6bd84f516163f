#include "sim/scene_render.hpp"

#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <random>

namespace handeye {
namespace {

constexpr int kSupersample = 6;  // samples per axis in a pixel that straddles an edge

// Everything render() needs per sample, with the target pose and the laser plane in the camera frame.
struct SceneGeometry {
  Eigen::Matrix3d R_target_camera;
  Eigen::Vector3d t_target_camera;
  Eigen::Vector3d plane_normal;  // target plane in the camera frame: normal . p = plane_d
  double plane_d;
  Eigen::Vector3d laser_normal;  // laser plane in the camera frame: laser_normal . p = laser_d
  double laser_d;
};

struct Sample {
  double albedo;
  double laser;  // relative irradiance of the light sheet, 0..1
};

// The circle target's albedo at a point of its plane (target frame, mm).
struct CircleAlbedo {
  CircleAlbedo(const TargetSpec& target, const Illumination& light) : t(target), l(light) {
    for (int k = 0; k < t.guide_lines; ++k) {
      const double a = k * std::numbers::pi / t.guide_lines;
      guide_normals.emplace_back(-std::sin(a), std::cos(a));
    }
  }
  double operator()(const Eigen::Vector2d& g) const {
    const double half = t.plate_size_mm / 2.0;
    if (std::abs(g.x()) > half || std::abs(g.y()) > half) return l.background;
    if (g.squaredNorm() < t.radius_mm() * t.radius_mm()) return l.black;
    for (const Eigen::Vector2d& n : guide_normals)
      if (std::abs(n.dot(g)) < t.guide_line_width_mm / 2.0) return l.black;
    return l.white;
  }
  const TargetSpec& t;
  const Illumination& l;
  std::vector<Eigen::Vector2d> guide_normals;  // unit normals of the guide lines in the target plane
};

// The chessboard's: its squares, a white margin, then background.
struct ChessboardAlbedo {
  double operator()(const Eigen::Vector2d& g) const {
    if (std::abs(g.x()) > board.half_width_mm() || std::abs(g.y()) > board.half_height_mm())
      return l.background;
    return board.black_at(g.x(), g.y()) ? l.black : l.white;
  }
  const ChessboardSpec& board;
  const Illumination& l;
};

// The sample seen along a normalised ray; a ray that misses the plate sees background.
template <typename Albedo>
Sample sample(const Eigen::Vector2d& ray2, const SceneGeometry& geo, const Albedo& albedo,
              const Illumination& l) {
  auto p = SensorModel::intersect(ray2, geo.plane_normal, geo.plane_d);
  if (!p) return {l.background, 0.0};
  const Eigen::Vector3d g = geo.R_target_camera * *p + geo.t_target_camera;
  const double d = geo.laser_normal.dot(*p) - geo.laser_d;
  const double s = l.stripe_sigma_mm;
  return {albedo(Eigen::Vector2d(g.head<2>())), std::exp(-0.5 * d * d / (s * s))};
}

// A level (8-bit scale) plus noise, clipped, into pixel (u, v) of an 8- or 16-bit image.
struct PixelWriter {
  PixelWriter(const Illumination& light, std::uint64_t noise_seed, int depth)
      : scale(depth == 8 ? 1.0 : 257.0),
        full(depth == 8 ? 255.0 : 65535.0),
        rng(noise_seed),
        noisy(light.noise > 0.0),
        noise(0.0, noisy ? light.noise * scale : 1.0) {}  // sigma must be > 0
  void operator()(cv::Mat& image, int v, int u, double level) {
    const double value = std::clamp(level * scale + (noisy ? noise(rng) : 0.0), 0.0, full);
    if (image.depth() == CV_8U)
      image.at<uint8_t>(v, u) = static_cast<uint8_t>(std::lround(value));
    else
      image.at<uint16_t>(v, u) = static_cast<uint16_t>(std::lround(value));
  }
  double scale, full;
  std::mt19937_64 rng;
  bool noisy;
  std::normal_distribution<double> noise;
};

// The mean of level(ray) over kSupersample^2 rays spread over a pixel (bilinear in its corner rays).
template <typename Level>
double supersample(const Eigen::Vector2d& c00, const Eigen::Vector2d& c10, const Eigen::Vector2d& c01,
                   const Eigen::Vector2d& c11, const Level& level) {
  double sum = 0.0;
  for (int sj = 0; sj < kSupersample; ++sj) {
    const double fy = (sj + 0.5) / kSupersample;
    for (int si = 0; si < kSupersample; ++si) {
      const double fx = (si + 0.5) / kSupersample;
      sum += level((1 - fy) * ((1 - fx) * c00 + fx * c10) + fy * ((1 - fx) * c01 + fx * c11));
    }
  }
  return sum / (kSupersample * kSupersample);
}

// Where a ray o + t d (camera frame) first meets a solid target: t, the point, the unit normal, and the
// facet (1...; a pixel whose corners see different facets is supersampled).
struct Hit {
  double t;
  Eigen::Vector3d p, n;
  int facet;
};

struct SphereSurface {
  std::optional<Hit> hit(const Eigen::Vector3d& o, const Eigen::Vector3d& d) const {
    const Eigen::Vector3d oc = o - centre;
    const double a = d.squaredNorm(), b = 2.0 * d.dot(oc), c = oc.squaredNorm() - radius * radius;
    const double disc = b * b - 4.0 * a * c;
    if (disc < 0.0) return std::nullopt;
    const double t = (-b - std::sqrt(disc)) / (2.0 * a);  // the near side: rays start outside
    if (t <= 0.0) return std::nullopt;
    const Eigen::Vector3d p = o + t * d;
    return Hit{t, p, (p - centre) / radius, 1};
  }
  Eigen::Vector3d centre;
  double radius;
};

// The gauge's flanks: 2 * crests planar strips between the breakpoints of its profile (frame W).
struct SawtoothSurface {
  SawtoothSurface(const Eigen::Isometry3d& T_camera_gauge, const SawtoothSpec& spec)
      : R_camera_gauge(T_camera_gauge.linear()),
        T_gauge_camera(T_camera_gauge.inverse()),
        half_width(spec.width_mm / 2.0) {
    xs.push_back(-spec.half_length_mm());
    for (int k = 0; k < spec.crests; ++k) {
      xs.push_back(spec.crest_x(k));
      xs.push_back(k + 1 < spec.crests ? spec.crest_x(k) + spec.pitch_mm / 2.0 : spec.half_length_mm());
    }
    for (double x : xs) zs.push_back(spec.height_at(x));
  }
  std::optional<Hit> hit(const Eigen::Vector3d& o_camera, const Eigen::Vector3d& d_camera) const {
    const Eigen::Vector3d o = T_gauge_camera * o_camera, d = T_gauge_camera.linear() * d_camera;
    std::optional<Hit> best;
    for (size_t k = 0; k + 1 < xs.size(); ++k) {
      const double slope = (zs[k + 1] - zs[k]) / (xs[k + 1] - xs[k]);
      const double denom = d.z() - slope * d.x();
      if (std::abs(denom) < 1e-12) continue;
      const double t = (zs[k] + slope * (o.x() - xs[k]) - o.z()) / denom;
      if (t <= 0.0 || (best && t >= best->t)) continue;
      const Eigen::Vector3d q = o + t * d;
      if (q.x() < xs[k] || q.x() > xs[k + 1] || std::abs(q.y()) > half_width) continue;
      best = Hit{t, o_camera + t * d_camera, R_camera_gauge * Eigen::Vector3d(-slope, 0.0, 1.0).normalized(),
                 static_cast<int>(k) + 1};
    }
    return best;
  }
  Eigen::Matrix3d R_camera_gauge;
  Eigen::Isometry3d T_gauge_camera;
  double half_width;
  std::vector<double> xs, zs;  // the profile's breakpoints and their heights
};

SceneGeometry geometry(const Eigen::Isometry3d& T_camera_target, const SensorModel& sensor) {
  SceneGeometry geo;
  const Eigen::Isometry3d T_target_camera = T_camera_target.inverse();
  geo.R_target_camera = T_target_camera.linear();
  geo.t_target_camera = T_target_camera.translation();
  geo.plane_normal = T_camera_target.linear().col(2);
  geo.plane_d = geo.plane_normal.dot(T_camera_target.translation());
  std::tie(geo.laser_normal, geo.laser_d) = sensor.laser_plane_camera();
  return geo;
}

}  // namespace

SceneRenderer::SceneRenderer(const SensorModel& sensor) : sensor_(sensor) {
  const int w = sensor.image_width, h = sensor.image_height;
  std::vector<Eigen::Vector2d> corners;
  corners.reserve(static_cast<size_t>(w + 1) * (h + 1));
  for (int j = 0; j <= h; ++j)
    for (int i = 0; i <= w; ++i) corners.emplace_back(i - 0.5, j - 0.5);  // pixel centres are integers
  const std::vector<Eigen::Vector2d> rays = sensor.normalize(corners);
  corner_rays_.reserve(rays.size());
  for (const Eigen::Vector2d& r : rays) corner_rays_.push_back(r.cast<float>());
}

cv::Mat SceneRenderer::render(const Eigen::Isometry3d& T_camera_target, const TargetSpec& target,
                              const Illumination& light, bool laser_on, std::uint64_t noise_seed,
                              int depth) const {
  return render_plane(T_camera_target, CircleAlbedo(target, light), light, laser_on, noise_seed, depth);
}

cv::Mat SceneRenderer::render(const Eigen::Isometry3d& T_camera_board, const ChessboardSpec& board,
                              const Illumination& light, bool laser_on, std::uint64_t noise_seed,
                              int depth) const {
  return render_plane(T_camera_board, ChessboardAlbedo{board, light}, light, laser_on, noise_seed, depth);
}

cv::Mat SceneRenderer::render(const Eigen::Isometry3d& T_camera_sphere, const SphereSpec& sphere,
                              const Illumination& light, bool laser_on, std::uint64_t noise_seed,
                              int depth) const {
  return render_solid(SphereSurface{T_camera_sphere.translation(), sphere.radius_mm()}, light, laser_on,
                      noise_seed, depth);
}

cv::Mat SceneRenderer::render(const Eigen::Isometry3d& T_camera_gauge, const SawtoothSpec& gauge,
                              const Illumination& light, bool laser_on, std::uint64_t noise_seed,
                              int depth) const {
  return render_solid(SawtoothSurface(T_camera_gauge, gauge), light, laser_on, noise_seed, depth);
}

template <typename Surface>
cv::Mat SceneRenderer::render_solid(const Surface& surface, const Illumination& light, bool laser_on,
                                    std::uint64_t noise_seed, int depth) const {
  const int w = sensor_.image_width, h = sensor_.image_height;
  const auto [laser_n, laser_d] = sensor_.laser_plane_camera();
  const Eigen::Vector3d emitter = sensor_.T_camera_laser * light.laser_origin_mm;
  const double sigma = light.stripe_sigma_mm;
  auto corner = [&](int i, int j) {
    return corner_rays_[static_cast<size_t>(j) * (w + 1) + i].cast<double>();
  };
  // The level seen along one ray: shading under a light at the camera, and the sheet where it meets the
  // surface first (a shadow ray from the emitter), weighted by the cosine of its incidence.
  auto level_of = [&](const Eigen::Vector2d& ray2) {
    const Eigen::Vector3d d(ray2.x(), ray2.y(), 1.0);
    const auto hit = surface.hit(Eigen::Vector3d::Zero(), d);
    if (!hit) return light.background * light.ambient;
    double level = light.white * light.ambient * (0.3 + 0.7 * std::max(0.0, -hit->n.dot(d.normalized())));
    const double off = laser_n.dot(hit->p) - laser_d;
    if (!laser_on || std::abs(off) > 8.0 * sigma) return level;
    const Eigen::Vector3d beam = hit->p - emitter;
    const auto first = surface.hit(emitter, beam);
    if (first && first->t < 1.0 - 1e-9) return level;  // in the shadow of a nearer part of the target
    const double incidence = std::max(0.0, -hit->n.dot(beam.normalized()));
    return level + light.white * light.laser * incidence * std::exp(-0.5 * off * off / (sigma * sigma));
  };

  std::vector<int> facet(static_cast<size_t>(w + 1) * (h + 1));
  for (int j = 0; j <= h; ++j)
    for (int i = 0; i <= w; ++i) {
      const Eigen::Vector2d r = corner(i, j);
      const auto hit = surface.hit(Eigen::Vector3d::Zero(), Eigen::Vector3d(r.x(), r.y(), 1.0));
      facet[static_cast<size_t>(j) * (w + 1) + i] = hit ? hit->facet : 0;
    }
  PixelWriter put(light, noise_seed, depth);
  cv::Mat image(h, w, depth == 8 ? CV_8UC1 : CV_16UC1);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const size_t k = static_cast<size_t>(v) * (w + 1) + u;
      const bool uniform =
          facet[k] == facet[k + 1] && facet[k] == facet[k + w + 1] && facet[k] == facet[k + w + 2];
      const Eigen::Vector2d c00 = corner(u, v), c10 = corner(u + 1, v), c01 = corner(u, v + 1),
                            c11 = corner(u + 1, v + 1);
      put(image, v, u,
          uniform ? level_of(0.25 * (c00 + c10 + c01 + c11)) : supersample(c00, c10, c01, c11, level_of));
    }
  }
  return image;
}

template <typename Albedo>
cv::Mat SceneRenderer::render_plane(const Eigen::Isometry3d& T_camera_target, const Albedo& albedo,
                                    const Illumination& light, bool laser_on, std::uint64_t noise_seed,
                                    int depth) const {
  const int w = sensor_.image_width, h = sensor_.image_height;
  const SceneGeometry geo = geometry(T_camera_target, sensor_);
  auto corner = [&](int i, int j) {
    return corner_rays_[static_cast<size_t>(j) * (w + 1) + i].cast<double>();
  };

  // Albedo and distance from the laser plane at every pixel corner. A pixel whose corners agree has that
  // albedo throughout (features are wider than a pixel); the others are supersampled. A pixel whose
  // corners all lie more than kFar sigmas on one side of the laser plane gets no light from the sheet
  // (under 1e-13 of it): only pixels near the stripe are sampled for it.
  const size_t corners = static_cast<size_t>(w + 1) * (h + 1);
  std::vector<float> corner_albedo(corners), corner_laser_d(corners);
  for (int j = 0; j <= h; ++j) {
    for (int i = 0; i <= w; ++i) {
      const size_t k = static_cast<size_t>(j) * (w + 1) + i;
      const auto p = SensorModel::intersect(corner(i, j), geo.plane_normal, geo.plane_d);
      if (!p) {
        corner_albedo[k] = static_cast<float>(light.background);
        corner_laser_d[k] = std::numeric_limits<float>::infinity();
        continue;
      }
      const Eigen::Vector3d g = geo.R_target_camera * *p + geo.t_target_camera;
      corner_albedo[k] = static_cast<float>(albedo(Eigen::Vector2d(g.head<2>())));
      corner_laser_d[k] = static_cast<float>(geo.laser_normal.dot(*p) - geo.laser_d);
    }
  }
  constexpr double kFar = 8.0;
  const float far_mm = static_cast<float>(kFar * light.stripe_sigma_mm);
  auto lit = [&](int u, int v) {  // the sheet may light this pixel
    const float d[4] = {corner_laser_d[static_cast<size_t>(v) * (w + 1) + u],
                        corner_laser_d[static_cast<size_t>(v) * (w + 1) + u + 1],
                        corner_laser_d[static_cast<size_t>(v + 1) * (w + 1) + u],
                        corner_laser_d[static_cast<size_t>(v + 1) * (w + 1) + u + 1]};
    const bool above = d[0] > far_mm && d[1] > far_mm && d[2] > far_mm && d[3] > far_mm;
    const bool below = d[0] < -far_mm && d[1] < -far_mm && d[2] < -far_mm && d[3] < -far_mm;
    return !above && !below;
  };

  PixelWriter put(light, noise_seed, depth);
  cv::Mat image(h, w, depth == 8 ? CV_8UC1 : CV_16UC1);
  const double laser = laser_on ? light.laser : 0.0;
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const Eigen::Vector2d c00 = corner(u, v), c10 = corner(u + 1, v), c01 = corner(u, v + 1),
                            c11 = corner(u + 1, v + 1);
      const float a00 = corner_albedo[static_cast<size_t>(v) * (w + 1) + u];
      const bool uniform = a00 == corner_albedo[static_cast<size_t>(v) * (w + 1) + u + 1] &&
                           a00 == corner_albedo[static_cast<size_t>(v + 1) * (w + 1) + u] &&
                           a00 == corner_albedo[static_cast<size_t>(v + 1) * (w + 1) + u + 1];
      double level = 0.0;
      if (uniform && (laser == 0.0 || !lit(u, v))) {
        level = a00 * light.ambient;
      } else if (uniform) {
        const Sample s = sample(Eigen::Vector2d(0.25 * (c00 + c10 + c01 + c11)), geo, albedo, light);
        level = a00 * (light.ambient + laser * s.laser);
      } else {
        level = supersample(c00, c10, c01, c11, [&](const Eigen::Vector2d& ray) {
          const Sample s = sample(ray, geo, albedo, light);
          return s.albedo * (light.ambient + laser * s.laser);
        });
      }
      put(image, v, u, level);
    }
  }
  return image;
}

}  // namespace handeye
