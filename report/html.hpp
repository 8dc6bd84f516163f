#pragma once
// `handeye report --html FILE`: one self-contained page (inline CSS and SVG, no script, nothing fetched)
// with the tables of the text report and its plots: residual per capture, the fixed point's scatter in
// the base frame, where the fixed points fell in the measuring range, the sawtooth's spacing errors. Over
// several calibrations of a method the summary leads, with one plot per figure (a dot per calibration);
// `each`: the per-calibration tables and plots too.

#include <string>

#include "report/model.hpp"

namespace handeye::report {

std::string html_page(const Report& report, bool each);

}  // namespace handeye::report
