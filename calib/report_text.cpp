// The human forms of a SolveReport: brief() for a log line, full() for the operator's summary.

#include <fmt/format.h>

#include <algorithm>
#include <numeric>

#include "calib/solve.hpp"

namespace handeye {
namespace {

// Indices of the `count` used captures with the largest residual norms.
std::vector<size_t> worst(const std::vector<CaptureResidual>& captures, size_t count) {
  std::vector<size_t> idx;
  for (size_t i = 0; i < captures.size(); ++i)
    if (captures[i].used) idx.push_back(i);
  count = std::min(count, idx.size());
  std::partial_sort(idx.begin(), idx.begin() + count, idx.end(), [&](size_t a, size_t b) {
    return captures[a].residual_mm.norm() > captures[b].residual_mm.norm();
  });
  idx.resize(count);
  return idx;
}

std::string tool_text(const EpsonPose& t) {
  return fmt::format("{:.4f}, {:.4f}, {:.4f}, {:.4f}, {:.4f}, {:.4f}", t.x_mm, t.y_mm, t.z_mm, t.u_deg,
                     t.v_deg, t.w_deg);
}

void append_matrix(std::string& out, const Eigen::Matrix4d& T) {
  for (int r = 0; r < 4; ++r)
    out += fmt::format("  [ {:10.6f} {:10.6f} {:10.6f} {:11.4f} ]\n", T(r, 0), T(r, 1), T(r, 2), T(r, 3));
}

void append_conditioning(std::string& out, const Observability& o) {
  std::string sv;
  for (Eigen::Index i = 0; i < o.singular_values.size(); ++i)
    sv += fmt::format(" {:.3g}", o.singular_values(i));
  out +=
      fmt::format("Conditioning: condition number {:.1f}; singular values (mm/mm, lever arm {:.1f} mm):{}\n",
                  o.condition_number, o.lever_arm_mm, sv);
  out += fmt::format(
      "  fixed point in the sensor frame: x_L [{:.2f}, {:.2f}]  y_L [{:.2f}, {:.2f}]  "
      "z_L [{:.2f}, {:.2f}] mm\n",
      o.p_sensor_min.x(), o.p_sensor_max.x(), o.p_sensor_min.y(), o.p_sensor_max.y(), o.p_sensor_min.z(),
      o.p_sensor_max.z());
  out += fmt::format("  flange rotation spread (principal std): {:.2f}, {:.2f}, {:.2f} deg\n",
                     o.rotation_spread_deg(0), o.rotation_spread_deg(1), o.rotation_spread_deg(2));
}

void append_captures(std::string& out, const SolveReport& r) {
  const std::vector<size_t> worst3 = worst(r.captures, 3);
  out +=
      "Captures (residual = fixed point under X minus its mean, base frame, mm;\n"
      "          * among the 3 worst, ! outlier, - excluded):\n";
  out += fmt::format("  {:>8} {:>3} {:>9} {:>9} {:>9}  {:>8} {:>8} {:>8} {:>8}\n", "id", "tgt", "x_L", "y_L",
                     "z_L", "dx", "dy", "dz", "|r|");
  for (size_t i = 0; i < r.captures.size(); ++i) {
    const CaptureResidual& c = r.captures[i];
    const bool is_worst = std::find(worst3.begin(), worst3.end(), i) != worst3.end();
    const char mark = !c.used ? '-' : c.outlier ? '!' : is_worst ? '*' : ' ';
    out += fmt::format("{} {:>8} {:>3} {:9.4f} {:9.4f} {:9.4f}  {:8.4f} {:8.4f} {:8.4f} {:8.4f}\n", mark,
                       c.id, c.target, c.p_sensor.x(), c.p_sensor.y(), c.p_sensor.z(), c.residual_mm.x(),
                       c.residual_mm.y(), c.residual_mm.z(), c.residual_mm.norm());
  }
}

}  // namespace

std::string SolveReport::brief() const {
  return fmt::format("{}: K {:.4f} mm, rms {:.4f} mm, {} of {} captures, tool ({}), {} warning(s)",
                     to_string(method), K_mm, rms_mm, used_count(), captures.size(), tool_text(tool),
                     warnings.size());
}

std::string SolveReport::full() const {
  std::string out =
      fmt::format("Method {}{}; {} of {} captures used\n", to_string(method),
                  termination.empty() ? "" : " (" + termination + ")", used_count(), captures.size());
  out += "X = T_flange_sensor (maps sensor-frame points into the flange frame; mm):\n";
  append_matrix(out, T_flange_sensor);
  out += fmt::format("Tool (Epson X, Y, Z, U, V, W; mm, deg): {}\n", tool_text(tool));
  const Eigen::Quaterniond q = quaternion();
  out += fmt::format("Quaternion (qx, qy, qz, qw): {:.8f}, {:.8f}, {:.8f}, {:.8f}\n", q.x(), q.y(), q.z(),
                     q.w());
  if (std_rotation_deg.allFinite())
    out += fmt::format(
        "Standard deviation: rotation about flange x, y, z {:.4f}, {:.4f}, {:.4f} deg; translation "
        "{:.4f}, {:.4f}, {:.4f} mm\n",
        std_rotation_deg.x(), std_rotation_deg.y(), std_rotation_deg.z(), std_translation_mm.x(),
        std_translation_mm.y(), std_translation_mm.z());
  for (size_t k = 0; k < fixed_points_base.size(); ++k)
    out += fmt::format("Fixed point {} (base frame): {:.4f}, {:.4f}, {:.4f} mm\n", k,
                       fixed_points_base[k].x(), fixed_points_base[k].y(), fixed_points_base[k].z());
  out += fmt::format("K (eq. 16): {:.4f} mm   RMS residual: {:.4f} mm   outlier threshold: {:.4f} mm\n", K_mm,
                     rms_mm, outlier_threshold_mm);
  append_conditioning(out, observability);
  append_captures(out, *this);
  if (!warnings.empty()) {
    out += "Warnings:\n";
    for (const std::string& w : warnings) out += "  - " + w + "\n";
  }
  return out;
}

}  // namespace handeye
