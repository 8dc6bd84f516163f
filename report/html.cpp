#include "report/html.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "report/summary.hpp"
#include "report/svg.hpp"
#include "report/tables.hpp"

namespace handeye::report {
namespace {

constexpr std::string_view kLeftOutColour = "#a3abb5", kMeanColour = "#1d232b";
constexpr double kUmPerMm = 1000.0;
// Two plots side by side fill the page's 1240 px column (legible in a 1280 px window); three of the
// summary's.
constexpr int kPlotWidth = 600, kSummaryPlotWidth = 390;

constexpr std::string_view kStyle = R"(
body { font-family: "DejaVu Sans", Arial, sans-serif; font-size: 14px; color: #1d232b; background: #fff;
       margin: 0 auto; padding: 16px 20px 40px; max-width: 1240px; }
h1 { font-size: 24px; margin: 8px 0 4px; }
h2 { font-size: 18px; margin: 28px 0 8px; border-bottom: 1px solid #c9d0d8; padding-bottom: 4px; }
p.lead { color: #4a5360; margin: 0 0 12px; }
table { border-collapse: collapse; margin: 6px 0; }
div.wide { overflow-x: auto; }
th, td { padding: 3px 10px; border-bottom: 1px solid #e1e5ea; }
th { background: #e4e9ef; text-align: center; font-weight: 600; }
td { text-align: right; font-variant-numeric: tabular-nums; }
td.l, th.l { text-align: left; }
td.paper, th.paper { color: #6a7380; font-style: italic; }
th.group, td.group { border-left: 2px solid #c9d0d8; }
ul.notes { color: #4a5360; font-size: 13px; margin: 4px 0 0; padding-left: 20px; }
.sw { display: inline-block; width: 11px; height: 11px; margin-right: 6px; vertical-align: -1px; }
.plots { display: flex; flex-wrap: wrap; gap: 16px 20px; }
figure { margin: 0; }
figcaption { color: #4a5360; font-size: 13px; max-width: 590px; margin-top: 2px; }
p.none { color: #4a5360; font-style: italic; }
ul.verdicts { margin: 8px 0 12px; padding-left: 20px; }
.summary figcaption { max-width: 380px; }
)";

std::string html_cell(const Cell& c, bool header, bool left, bool group) {
  const std::string tag = header ? "th" : "td";
  std::vector<std::string> classes;
  if (left) classes.push_back("l");
  if (c.paper) classes.push_back("paper");
  if (group) classes.push_back("group");
  std::string attrs;
  if (c.span > 1) attrs += fmt::format(" colspan=\"{}\"", c.span);
  if (!classes.empty()) attrs += fmt::format(" class=\"{}\"", fmt::join(classes, " "));
  const std::string swatch =
      c.colour.empty() ? std::string()
                       : fmt::format("<span class=\"sw\" style=\"background:{}\"></span>", c.colour);
  return fmt::format("<{0}{1}>{2}{3}</{0}>", tag, attrs, swatch, html_escape(c.text));
}

std::string html_row(const Table& t, const std::vector<Cell>& row, bool header) {
  std::string out = "<tr>";
  size_t column = 0;
  for (const Cell& c : row) {
    const bool left =
        column == 0 || (c.span == 1 && column < t.left_aligned.size() && t.left_aligned[column]);
    const bool group = column < t.group_start.size() && t.group_start[column];
    out += html_cell(c, header, left && !c.paper, group);
    column += static_cast<size_t>(c.span);
  }
  return out + "</tr>\n";
}

std::string html_table(const Table& t) {
  std::string out = fmt::format("<h2>{}</h2>\n", html_escape(t.title));
  if (!t.rows.empty()) {
    out += "<div class=\"wide\"><table>\n<thead>\n";  // a wide table scrolls, not cut at the page's edge
    for (const auto& row : t.header) out += html_row(t, row, true);
    out += "</thead>\n<tbody>\n";
    for (const auto& row : t.rows) out += html_row(t, row, false);
    out += "</tbody>\n</table></div>\n";
  }
  if (!t.notes.empty()) {
    out += "<ul class=\"notes\">\n";
    for (const std::string& n : t.notes) out += fmt::format("<li>{}</li>\n", html_escape(n));
    out += "</ul>\n";
  }
  return out;
}

std::string html_figure(const std::string& svg, std::string_view caption) {
  return fmt::format("<figure>\n{}<figcaption>{}</figcaption>\n</figure>\n", svg, html_escape(caption));
}

std::string html_section(std::string_view title, const std::string& figures, std::string_view none) {
  const std::string body = figures.empty() ? fmt::format("<p class=\"none\">{}</p>\n", html_escape(none))
                                           : fmt::format("<div class=\"plots\">\n{}</div>\n", figures);
  return fmt::format("<h2>{}</h2>\n{}", html_escape(title), body);
}

// The largest |residual| of any calibration's capture, µm: one scale for all, so that they compare at a
// glance.
double html_residual_extent(const Report& report) {
  double top = 0.0;
  for (const Calibration& c : report.calibrations)
    for (const CaptureRow& row : c.captures)
      if (std::isfinite(row.residual_mm)) top = std::max(top, row.residual_mm * kUmPerMm);
  return top > 0 ? top * 1.08 : 1.0;
}

// |residual| per capture of one calibration, used captures in its colour, left-out ones grey.
std::string html_residual_plot(const Report& report, int index) {
  const Calibration& c = report.calibrations[static_cast<size_t>(index)];
  std::vector<std::string> ids;
  for (const CaptureRow& row : c.captures) ids.push_back(row.id);
  SvgPlot::Layout layout;
  layout.width = kPlotWidth;
  layout.bottom = SvgPlot::category_margin(ids, layout.panel_width());
  const double n = static_cast<double>(ids.size());
  SvgPlot plot(fmt::format("residual-{}", index), layout, {-0.5, n - 0.5},
               nice_range(0.0, html_residual_extent(report)),
               fmt::format("{}: K {} mm, RMS {} mm", calibration_label(report, index), format_mm(c.K_mm),
                           format_mm(c.rms_mm)),
               "capture id", "|residual| (µm)");
  plot.set_categories(ids);
  plot.legend(series_colour(index), Mark::box, "used in the solve");
  if (c.used_count() < static_cast<int>(c.captures.size()))
    plot.legend(kLeftOutColour, Mark::box, "left out");
  for (size_t i = 0; i < c.captures.size(); ++i) {
    const CaptureRow& row = c.captures[i];
    if (!std::isfinite(row.residual_mm)) continue;
    const double x = static_cast<double>(i), um = row.residual_mm * kUmPerMm;
    plot.bar(x - 0.35, x + 0.35, 0.0, um, row.used ? series_colour(index) : kLeftOutColour,
             fmt::format("{}: {:.1f} µm{}", row.id, um, row.used ? "" : " (left out)"));
  }
  return html_figure(plot.svg(),
                     "The length of each capture's residual: the distance between its fixed point "
                     "mapped into the base frame with X and the solved fixed point (one scale for "
                     "every calibration).");
}

// The largest |deviation from the mean| of any verification point on any axis, µm.
double html_scatter_extent(const Report& report) {
  double extent = 0.0;
  for (const Verification& v : report.verifications)
    for (const Verification::Point& p : v.points)
      extent = std::max(extent, ((p.base - v.mean_base) * kUmPerMm).cwiseAbs().maxCoeff());
  return extent > 0 ? extent * 1.1 : 1.0;
}

// One scatter panel: axis a horizontal, axis b vertical (0 x, 1 y, 2 z), about each verification's mean.
std::string html_scatter_panel(const Report& report, int a, int b) {
  static constexpr std::string_view kAxis[] = {"x", "y", "z"};
  const Range r = nice_range(-html_scatter_extent(report), html_scatter_extent(report));
  SvgPlot::Layout layout;
  layout.width = kPlotWidth;
  layout.panel_height = layout.panel_width();  // square: a micrometre is as long across as up
  SvgPlot plot(fmt::format("scatter-{}{}", kAxis[a], kAxis[b]), layout, r, r,
               fmt::format("Fixed point in the base frame: {}-{}", kAxis[a], kAxis[b]),
               fmt::format("{} − mean (µm)", kAxis[a]), fmt::format("{} − mean (µm)", kAxis[b]));
  plot.set_step(nice_step(r.span()));
  plot.reference_line_y(0.0);
  for (const Verification& v : report.verifications) {
    const std::string_view colour = series_colour(v.calibration);
    plot.legend(colour, Mark::dot,
                fmt::format("{}: K {} mm, n {}", calibration_label(report, v.calibration), format_mm(v.K_mm),
                            v.points.size()));
    for (const Verification::Point& p : v.points) {
      const Eigen::Vector3d d = (p.base - v.mean_base) * kUmPerMm;
      plot.marker(d(a), d(b), colour, Mark::dot,
                  fmt::format("{}: {:+.1f}, {:+.1f}, {:+.1f} µm", p.id, d.x(), d.y(), d.z()));
    }
  }
  return plot.svg();
}

std::string html_scatter_plots(const Report& report) {
  if (report.verifications.empty()) return {};
  return html_figure(
             html_scatter_panel(report, 0, 1),
             "Each verification pose's fixed point mapped into the base frame with its calibration's X, "
             "less their mean; seen from above.") +
         html_figure(html_scatter_panel(report, 0, 2), "The same points seen from the side (x-z).");
}

// A point of the measuring-range plot: x_L, z_L, and how it is drawn.
struct HtmlRangePoint {
  int calibration;
  double x, z;
  std::string_view colour;
  Mark mark;
  std::string tip;
};

// Every calibration's captures (dots, grey when left out) and its verifications' points (rings).
std::vector<HtmlRangePoint> html_range_points(const Report& report) {
  std::vector<HtmlRangePoint> out;
  for (size_t i = 0; i < report.calibrations.size(); ++i) {
    const int index = static_cast<int>(i);
    for (const CaptureRow& c : report.calibrations[i].captures)
      if (c.point_sensor)
        out.push_back({index, c.point_sensor->x(), c.point_sensor->z(),
                       c.used ? series_colour(index) : kLeftOutColour, Mark::dot,
                       fmt::format("capture {}: x_L {:.2f}, z_L {:.2f} mm{}", c.id, c.point_sensor->x(),
                                   c.point_sensor->z(), c.used ? "" : " (left out)")});
  }
  for (const Verification& v : report.verifications)
    for (const Verification::Point& p : v.points)
      if (p.sensor)
        out.push_back(
            {v.calibration, p.sensor->x(), p.sensor->z(), series_colour(v.calibration), Mark::ring,
             fmt::format("verification {}: x_L {:.2f}, z_L {:.2f} mm", p.id, p.sensor->x(), p.sensor->z())});
  return out;
}

void html_range_legend(const std::vector<HtmlRangePoint>& points, int index, SvgPlot& plot) {
  auto has = [&](Mark mark, bool left_out) {
    return std::any_of(points.begin(), points.end(), [&](const HtmlRangePoint& p) {
      return p.calibration == index && p.mark == mark && (p.colour == kLeftOutColour) == left_out;
    });
  };
  if (has(Mark::dot, false)) plot.legend(series_colour(index), Mark::dot, "calibration capture");
  if (has(Mark::dot, true)) plot.legend(kLeftOutColour, Mark::dot, "left out");
  if (has(Mark::ring, false)) plot.legend(series_colour(index), Mark::ring, "verification pose");
}

// One panel per calibration (points of two methods made from the same plan would hide each other), all
// to the same scale, a millimetre as long across as up.
std::string html_range_plots(const Report& report) {
  const std::vector<HtmlRangePoint> points = html_range_points(report);
  if (points.empty()) return {};
  Range x{points[0].x, points[0].x}, z{points[0].z, points[0].z};
  for (const HtmlRangePoint& p : points)
    x = {std::min(x.lo, p.x), std::max(x.hi, p.x)}, z = {std::min(z.lo, p.z), std::max(z.hi, p.z)};
  const double pad = std::max({x.span(), z.span(), 1.0}) * 0.08;
  x = {x.lo - pad, x.hi + pad}, z = {z.lo - pad, z.hi + pad};
  SvgPlot::Layout layout;
  layout.width = kPlotWidth;
  layout.panel_height =
      std::clamp(static_cast<int>(layout.panel_width() * z.span() / x.span()), 260, layout.panel_width());
  equal_aspect(x, z, layout.panel_width(), layout.panel_height);
  std::string out;
  for (size_t i = 0; i < report.calibrations.size(); ++i) {
    const int index = static_cast<int>(i);
    SvgPlot plot(fmt::format("range-{}", i), layout, x, z,
                 fmt::format("{}: fixed point in the laser plane", calibration_label(report, index)),
                 "x_L (mm, along the line)", "z_L (mm, into the range)");
    plot.set_step(nice_step(std::max(x.span(), z.span())));
    html_range_legend(points, index, plot);
    for (const HtmlRangePoint& p : points)
      if (p.calibration == index) plot.marker(p.x, p.z, p.colour, p.mark, p.tip);
    out += html_figure(
        plot.svg(), i == 0 ? "Where each capture's fixed point lay in the laser plane (sensor frame): spread "
                             "over the measuring range, it determines X's rotation better than clustered "
                             "(DESIGN.md 3)."
                           : fmt::format("The same for {}.", calibration_label(report, index)));
  }
  return out;
}

std::string html_spacing_label(const Spacing& s) {
  return fmt::format("{}–{}", s.from, s.to);
}

// measured - nominal per spacing, one bar per measurement, spacings ordered by length.
std::string html_spacing_plot(const Report& report) {
  std::map<std::pair<double, std::pair<int, int>>, std::string> order;
  double lo = 0.0, hi = 0.0;
  for (const Measurement& m : report.measurements)
    for (const Spacing& s : m.spacings) {
      order[{s.nominal_mm, {s.from, s.to}}] = html_spacing_label(s);
      lo = std::min(lo, (s.measured_mm - s.nominal_mm) * kUmPerMm);
      hi = std::max(hi, (s.measured_mm - s.nominal_mm) * kUmPerMm);
    }
  if (order.empty()) return {};
  std::vector<std::string> labels;
  for (const auto& [key, label] : order) labels.push_back(label);
  SvgPlot::Layout layout;
  layout.width =
      std::clamp(static_cast<int>(labels.size() * 14 * report.measurements.size()) + 120, kPlotWidth, 1220);
  layout.bottom = SvgPlot::category_margin(labels, layout.panel_width());
  const double margin = std::max(hi - lo, 1.0) * 0.08;
  SvgPlot plot("spacing", layout, {-0.5, labels.size() - 0.5}, nice_range(lo - margin, hi + margin),
               "Sawtooth gauge: spacing error per pair of crests",
               "crests (from–to, ordered by nominal distance)", "measured − nominal (µm)");
  plot.set_categories(labels);
  plot.reference_line_y(0.0);
  const double width = 0.8 / static_cast<double>(report.measurements.size());
  for (size_t k = 0; k < report.measurements.size(); ++k) {
    const Measurement& m = report.measurements[k];
    plot.legend(
        series_colour(m.calibration), Mark::box,
        fmt::format("{}: rmse {} mm", calibration_label(report, m.calibration), format_mm(m.rmse_mm)));
    for (const Spacing& s : m.spacings) {
      const auto at = std::find(labels.begin(), labels.end(), html_spacing_label(s)) - labels.begin();
      const double x0 = static_cast<double>(at) - 0.4 + width * static_cast<double>(k);
      const double um = (s.measured_mm - s.nominal_mm) * kUmPerMm;
      plot.bar(x0 + 0.05 * width, x0 + 0.95 * width, 0.0, um, series_colour(m.calibration),
               fmt::format("crests {}: {:.4f} mm of {:.4f} ({:+.1f} µm)", html_spacing_label(s),
                           s.measured_mm, s.nominal_mm, um));
    }
  }
  return html_figure(plot.svg(), "The distance between two crest lines as measured, less its nominal value.");
}

// One figure of the summary: each calibration a dot in its group's column, the group's mean a line.
std::string html_summary_plot(const Report& report, const Quantity& q, size_t k) {
  double top = 0.0;
  for (const auto& values : q.values)
    for (const Quantity::Value& v : values) top = std::max(top, v.value);
  SvgPlot::Layout layout;
  layout.width = kSummaryPlotWidth;
  layout.panel_height = 200;
  layout.left = 64;
  const std::vector<int> groups = summary_groups(report);
  std::vector<std::string> categories;
  for (int g : groups) categories.push_back(group_name(g));
  // The groups' names, no axis label: two fit flat; four may need turning (less the axis label's room).
  layout.bottom = groups.size() > 2 ? SvgPlot::category_margin(categories, layout.panel_width()) - 24 : 32;
  const Range y = nice_range(0.0, top * 1.1);
  SvgPlot plot(fmt::format("summary-{}", k), layout, {-0.5, static_cast<double>(groups.size()) - 0.5}, y,
               q.name, "", q.unit);
  plot.set_categories(categories);
  plot.legend(kMeanColour, Mark::box, "mean");
  for (size_t column = 0; column < groups.size(); ++column) {
    const int g = groups[column];
    const std::vector<Quantity::Value>& values = q.values[static_cast<size_t>(g)];
    const double x = static_cast<double>(column), n = static_cast<double>(values.size());
    if (values.empty()) continue;
    const double mean = q.stats(g).mean, px = y.span() / layout.panel_height;
    plot.bar(x - 0.3, x + 0.3, mean - px, mean + px, kMeanColour,
             fmt::format("{}: mean {} {}", group_name(g), format_mm(mean), q.unit));
    for (size_t i = 0; i < values.size(); ++i) {
      const double spread = n > 1 ? -0.2 + 0.4 * static_cast<double>(i) / (n - 1) : 0.0;
      plot.marker(x + spread, values[i].value, group_colour(g), Mark::dot,
                  fmt::format("{}: {} {}", calibration_label(report, values[i].calibration),
                              format_mm(values[i].value), q.unit));
    }
  }
  const std::string paper = std::isfinite(q.paper[0])
                                ? fmt::format(" The paper: {} planar target, {} sphere.",
                                              format_mm(q.paper[0]), format_mm(q.paper[1]))
                                : "";
  return html_figure(plot.svg(), "Each dot a calibration, the line its method's mean." + paper);
}

std::string html_summary(const Report& report) {
  const std::vector<Quantity> quantities = summary_quantities(report);
  std::string out = html_table(summary_table(report, quantities));
  if (quantities.empty()) return out;
  out +=
      "<p class=\"lead\">Verdict per figure (lower is better; a difference is clear when it exceeds the "
      "pooled sd of the two methods' calibrations):</p>\n<ul class=\"verdicts\">\n";
  for (const Quantity& q : quantities)
    for (const std::string& v : verdicts(q)) out += fmt::format("<li>{}</li>\n", html_escape(v));
  out += "</ul>\n<div class=\"plots summary\">\n";
  for (size_t k = 0; k < quantities.size(); ++k) out += html_summary_plot(report, quantities[k], k);
  return out + "</div>\n";
}

std::string html_header(const Report& report) {
  return fmt::format(
      "<h1>Hand-eye calibration report</h1>\n<p class=\"lead\">{} calibration(s), {} repeatability "
      "verification(s), "
      "{} sawtooth measurement(s), beside Wu et al. 2023 (Tables 3 and 4: planar target against standard "
      "sphere). Written by <code>handeye report</code>.</p>\n",
      report.calibrations.size(), report.verifications.size(), report.measurements.size());
}

}  // namespace

std::string html_page(const Report& report, bool each) {
  std::string out = fmt::format(
      "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>handeye report</title>\n"
      "<style>{}</style>\n</head>\n<body>\n",
      kStyle);
  out += html_header(report);
  if (wants_summary(report)) out += html_summary(report);
  if (!report.robot_runs.empty()) out += html_table(robot_runs_table(report));
  if (!report.timings.empty()) out += html_table(timing_table(report));
  if (!each)
    return out + fmt::format(
                     "<p class=\"none\">Per-calibration tables and plots left out for {} calibrations: "
                     "<code>handeye report --each</code> shows them.</p>\n</body>\n</html>\n",
                     report.calibrations.size());
  std::string residuals;
  for (size_t i = 0; i < report.calibrations.size(); ++i)
    if (!report.calibrations[i].captures.empty())
      residuals += html_residual_plot(report, static_cast<int>(i));
  out += html_table(calibrations_table(report));
  out += html_table(table3(report));
  out += html_table(table4(report));
  out += html_section("Residual per capture", residuals, "No calibration lists its captures.");
  out += html_section("The fixed point's scatter in the base frame", html_scatter_plots(report),
                      "No verification among the directories given.");
  out += html_section("Where the fixed points fell in the measuring range", html_range_plots(report),
                      "No capture gives its point_sensor.");
  out += html_section("Sawtooth spacing errors", html_spacing_plot(report),
                      "No sawtooth measurement with spacings among the directories given.");
  return out + "</body>\n</html>\n";
}

}  // namespace handeye::report
