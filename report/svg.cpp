#include "report/svg.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace handeye::report {
namespace {

// DejaVu Sans at 12 px averages about 7 px a character: enough to lay labels out without measuring.
constexpr double kCharPx = 7.0;
constexpr int kMinRotatedSlotPx = 14;

int svg_decimals(double step) {
  return step >= 1.0 ? 0 : static_cast<int>(std::ceil(-std::log10(step) - 1e-9));
}

std::string svg_tick_label(double v, double step) {
  if (std::abs(v) < step * 1e-6) v = 0.0;  // no "-0"
  return fmt::format("{:.{}f}", v, svg_decimals(step));
}

std::vector<double> svg_ticks(Range r, double step) {
  std::vector<double> out;
  for (double v = std::ceil(r.lo / step - 1e-9) * step; v <= r.hi + step * 1e-9; v += step) out.push_back(v);
  return out;
}

std::string svg_text(double x, double y, std::string_view anchor, std::string_view text,
                     std::string_view extra = "") {
  return fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\" text-anchor=\"{}\"{}>{}</text>\n", x, y, anchor, extra,
                     html_escape(text));
}

// A legend or data mark centred at (x, y) px; a tip becomes its hover text.
std::string svg_mark(double x, double y, std::string_view colour, Mark mark, std::string_view tip = {}) {
  std::string element;
  switch (mark) {
    case Mark::box:
      element = fmt::format("rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"11\" height=\"11\" fill=\"{}\"", x - 5.5,
                            y - 5.5, colour);
      break;
    case Mark::dot:
      element = fmt::format("circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"4.5\" fill=\"{}\"", x, y, colour);
      break;
    case Mark::ring:
      element = fmt::format(
          "circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"4.5\" fill=\"none\" stroke=\"{}\" stroke-width=\"2\"", x, y,
          colour);
      break;
  }
  if (tip.empty()) return "<" + element + "/>";
  const std::string name = mark == Mark::box ? "rect" : "circle";
  return fmt::format("<{}><title>{}</title></{}>", element, html_escape(tip), name);
}

// Every k-th category label, so that rotated labels do not overlap.
int svg_label_stride(size_t n, double panel_px) {
  const double slot = panel_px / static_cast<double>(std::max<size_t>(n, 1));
  return std::max(1, static_cast<int>(std::ceil(kMinRotatedSlotPx / slot)));
}

bool svg_labels_fit_flat(const std::vector<std::string>& labels, double panel_px) {
  size_t longest = 0;
  for (const std::string& l : labels) longest = std::max(longest, l.size());
  return panel_px / static_cast<double>(std::max<size_t>(labels.size(), 1)) >= kCharPx * longest + 6;
}

}  // namespace

double nice_step(double span, int count) {
  if (!(span > 0.0) || !std::isfinite(span)) return 1.0;
  const double raw = span / std::max(count, 1);
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  for (double f : {1.0, 2.0, 5.0})
    if (f * magnitude >= raw * (1.0 - 1e-9)) return f * magnitude;
  return 10.0 * magnitude;
}

Range nice_range(double lo, double hi, int count) {
  if (!std::isfinite(lo) || !std::isfinite(hi)) return {0.0, 1.0};
  if (hi - lo < 1e-9 * std::max(1.0, std::abs(lo))) {
    const double pad = std::max(std::abs(lo) * 0.05, 1e-3);
    lo -= pad, hi += pad;
  }
  const double step = nice_step(hi - lo, count);
  return {std::floor(lo / step + 1e-9) * step, std::ceil(hi / step - 1e-9) * step};
}

void equal_aspect(Range& x, Range& y, double width_px, double height_px) {
  const double per_px = std::max(x.span() / width_px, y.span() / height_px);
  auto widen = [](Range& r, double span) {
    const double centre = (r.lo + r.hi) / 2.0;
    r = {centre - span / 2.0, centre + span / 2.0};
  };
  widen(x, per_px * width_px);
  widen(y, per_px * height_px);
}

std::string html_escape(std::string_view text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

int SvgPlot::category_margin(const std::vector<std::string>& labels, int panel_width) {
  if (svg_labels_fit_flat(labels, panel_width)) return 56;
  size_t longest = 0;
  for (const std::string& l : labels) longest = std::max(longest, l.size());
  return 44 + static_cast<int>(kCharPx * static_cast<double>(longest));
}

SvgPlot::SvgPlot(std::string id, Layout layout, Range x, Range y, std::string title, std::string x_label,
                 std::string y_label)
    : id_(std::move(id)),
      layout_(layout),
      x_(x),
      y_(y),
      title_(std::move(title)),
      x_label_(std::move(x_label)),
      y_label_(std::move(y_label)) {}

double SvgPlot::px(double x) const {
  return (x - x_.lo) / x_.span() * layout_.panel_width();
}

double SvgPlot::py(double y) const {
  return (y_.hi - y) / y_.span() * layout_.panel_height;
}

void SvgPlot::bar(double x0, double x1, double y0, double y1, std::string_view fill, std::string_view tip) {
  const double left = px(std::min(x0, x1)), right = px(std::max(x0, x1));
  const double top = py(std::max(y0, y1)), bottom = py(std::min(y0, y1));
  body_ += fmt::format(
      "<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"{:.1f}\" height=\"{:.1f}\" "
      "fill=\"{}\"><title>{}</title></rect>\n",
      left, top, std::max(right - left, 1.0), std::max(bottom - top, 1.0), fill, html_escape(tip));
}

void SvgPlot::marker(double x, double y, std::string_view colour, Mark mark, std::string_view tip) {
  body_ += svg_mark(px(x), py(y), colour, mark, tip) + "\n";
}

void SvgPlot::reference_line_y(double y) {
  body_ += fmt::format("<line x1=\"0\" y1=\"{0:.1f}\" x2=\"{1}\" y2=\"{0:.1f}\" stroke=\"#444\"/>\n", py(y),
                       layout_.panel_width());
}

void SvgPlot::legend(std::string_view colour, Mark mark, std::string_view label) {
  legend_.push_back({std::string(colour), mark, std::string(label)});
}

std::string SvgPlot::grid_and_ticks() const {
  const double x_step = step_ > 0 ? step_ : nice_step(x_.span());
  const double y_step = step_ > 0 ? step_ : nice_step(y_.span());
  const int w = layout_.panel_width(), h = layout_.panel_height;
  std::string out;
  for (double v : svg_ticks(y_, y_step)) {
    const double y = py(v);
    out += fmt::format("<line x1=\"0\" y1=\"{0:.1f}\" x2=\"{1}\" y2=\"{0:.1f}\" stroke=\"{2}\"/>\n", y, w,
                       kGridStroke);
    out += fmt::format("<line x1=\"-5\" y1=\"{0:.1f}\" x2=\"0\" y2=\"{0:.1f}\" stroke=\"#555\"/>\n", y);
    out += svg_text(-8, y + 4, "end", svg_tick_label(v, y_step));
  }
  if (!categories_.empty()) return out + x_category_labels();
  for (double v : svg_ticks(x_, x_step)) {
    const double x = px(v);
    out += fmt::format("<line x1=\"{0:.1f}\" y1=\"0\" x2=\"{0:.1f}\" y2=\"{1}\" stroke=\"{2}\"/>\n", x, h,
                       kGridStroke);
    out += fmt::format("<line x1=\"{0:.1f}\" y1=\"{1}\" x2=\"{0:.1f}\" y2=\"{2}\" stroke=\"#555\"/>\n", x, h,
                       h + 5);
    out += svg_text(x, h + 18, "middle", svg_tick_label(v, x_step));
  }
  return out;
}

std::string SvgPlot::x_category_labels() const {
  const int h = layout_.panel_height;
  std::string out;
  if (svg_labels_fit_flat(categories_, layout_.panel_width())) {
    for (size_t i = 0; i < categories_.size(); ++i)
      out += svg_text(px(static_cast<double>(i)), h + 18, "middle", categories_[i]);
    return out;
  }
  const int stride = svg_label_stride(categories_.size(), layout_.panel_width());
  for (size_t i = 0; i < categories_.size(); i += stride) {
    const double x = px(static_cast<double>(i)) + 4, y = h + 8;
    out +=
        svg_text(x, y, "end", categories_[i], fmt::format(" transform=\"rotate(-90 {:.1f} {:.1f})\"", x, y));
  }
  return out;
}

// The legend under the title, wrapped to the picture's width; rows: how many lines it took.
std::string SvgPlot::legend_svg(int& rows) const {
  std::string out;
  const double right = layout_.width - layout_.right;
  double x = layout_.left, y = 40;
  rows = legend_.empty() ? 0 : 1;
  for (const LegendEntry& e : legend_) {
    const double w = 30 + kCharPx * static_cast<double>(e.label.size());
    if (x > layout_.left && x + w > right) x = layout_.left, y += 18, ++rows;
    out += svg_mark(x + 6, y - 4, e.colour, e.mark) + "\n";
    out += svg_text(x + 16, y, "start", e.label);
    x += w;
  }
  return out;
}

std::string SvgPlot::svg() const {
  int legend_rows = 0;
  const std::string legend = legend_svg(legend_rows);
  const int left = layout_.left, top = 30 + 18 * std::max(legend_rows, 1), w = layout_.panel_width(),
            h = layout_.panel_height, height = top + h + layout_.bottom;
  std::string out = fmt::format(
      "<svg width=\"{0}\" height=\"{1}\" viewBox=\"0 0 {0} {1}\" font-family=\"DejaVu Sans, Arial, "
      "sans-serif\" "
      "font-size=\"12\" role=\"img\">\n<title>{2}</title>\n",
      layout_.width, height, html_escape(title_));
  out += svg_text(left, 18, "start", title_, " font-size=\"14\" font-weight=\"bold\"");
  out += legend;
  out += fmt::format("<g transform=\"translate({} {})\">\n", left, top);
  out += fmt::format("<rect width=\"{}\" height=\"{}\" fill=\"{}\"/>\n", w, h, kPanelFill);
  out += grid_and_ticks();
  out += fmt::format(
      "<clipPath id=\"clip-{0}\"><rect width=\"{1}\" height=\"{2}\"/></clipPath>\n"
      "<g clip-path=\"url(#clip-{0})\">\n{3}</g>\n",
      id_, w, h, body_);
  out += fmt::format("<rect width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#555\"/>\n</g>\n", w, h);
  out += svg_text(left + w / 2.0, height - 10, "middle", x_label_, " font-size=\"13\"");
  const double yc = top + h / 2.0;
  out += svg_text(16, yc, "middle", y_label_,
                  fmt::format(" font-size=\"13\" transform=\"rotate(-90 16 {:.1f})\"", yc));
  return out + "</svg>\n";
}

}  // namespace handeye::report
