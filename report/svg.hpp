#pragma once
// Plots as inline SVG for `handeye report --html`: one panel with axes, tick labels and a legend, data
// drawn in data coordinates. Nothing is fetched and no script runs: the file reads the same anywhere.
// The panel (plot area) is a light grey rectangle, which is also how tests find the panels on a
// screenshot.

#include <string>
#include <string_view>
#include <vector>

namespace handeye::report {

// The panel's fill and its grid lines.
inline constexpr std::string_view kPanelFill = "#f3f5f8", kGridStroke = "#dde2e8";

struct Range {
  double lo = 0.0, hi = 1.0;
  double span() const { return hi - lo; }
};

// A step of 1, 2 or 5 x 10^k that divides span into about `count` intervals.
double nice_step(double span, int count = 6);
// [lo, hi] widened to multiples of its nice step; an empty or NaN range becomes a small one about it.
Range nice_range(double lo, double hi, int count = 6);
// Widens one of the ranges about its centre so that a unit is as long on x as on y in a w x h panel.
void equal_aspect(Range& x, Range& y, double width_px, double height_px);

std::string html_escape(std::string_view text);

enum class Mark { box, dot, ring };

class SvgPlot {
 public:
  // The picture is as wide as given and as tall as its title, legend (as many rows as it needs), panel and
  // bottom margin.
  struct Layout {
    int width = 590;         // px
    int panel_height = 260;  // px
    int left = 72, right = 16, bottom = 56;
    int panel_width() const { return width - left - right; }
  };

  // id must be unique in the page (it names the panel's clip path).
  SvgPlot(std::string id, Layout layout, Range x, Range y, std::string title, std::string x_label,
          std::string y_label);

  // A categorical x axis: category i is centred at x = i (give x the range [-0.5, n - 0.5]).
  void set_categories(std::vector<std::string> labels) { categories_ = std::move(labels); }
  // The bottom margin category labels need under a panel this wide (they turn upright when crowded).
  static int category_margin(const std::vector<std::string>& labels, int panel_width);
  // One tick step for both axes (equal-aspect plots); by default each axis has its own.
  void set_step(double step) { step_ = step; }

  // Data to pixels, measured from the panel's top left corner.
  double px(double x) const;
  double py(double y) const;

  // tip: the text a browser shows on hovering (an SVG <title>).
  void bar(double x0, double x1, double y0, double y1, std::string_view fill, std::string_view tip);
  void marker(double x, double y, std::string_view colour, Mark mark, std::string_view tip);
  void reference_line_y(double y);  // a horizontal line across the panel (zero)
  void legend(std::string_view colour, Mark mark, std::string_view label);

  std::string svg() const;

 private:
  std::string grid_and_ticks() const;  // in panel coordinates
  std::string x_category_labels() const;
  std::string legend_svg(int& rows) const;

  std::string id_;
  Layout layout_;
  Range x_, y_;
  std::string title_, x_label_, y_label_;
  std::vector<std::string> categories_;
  double step_ = 0.0;
  std::string body_;  // the data, clipped to the panel
  struct LegendEntry {
    std::string colour;
    Mark mark;
    std::string label;
  };
  std::vector<LegendEntry> legend_;
};

}  // namespace handeye::report
