#pragma once
// The tables of `handeye report`, built once and written twice: as text on stdout and as HTML. Columns
// per calibration, the paper's figures beside ours (Wu et al. 2023, Tables 3 and 4).

#include <string>
#include <string_view>
#include <vector>

#include "report/model.hpp"

namespace handeye::report {

// The colour of calibration i's series in every plot and its swatch in the tables (Okabe-Ito: told
// apart by most colour-blind readers too).
std::string_view series_colour(int calibration);
// "[1] planar target": how every table and plot names calibration i.
std::string calibration_label(const Report& report, int calibration);
// mm with 4 decimals, "-" when not given.
std::string format_mm(double v);

struct Cell {
  Cell(std::string text_ = {}, int span_ = 1, std::string colour_ = {}, bool paper_ = false)
      : text(std::move(text_)), span(span_), colour(std::move(colour_)), paper(paper_) {}
  std::string text;
  int span = 1;
  std::string colour;  // a swatch before the text (HTML only)
  bool paper = false;  // the paper's figure, set apart from ours (HTML only)
};

struct Table {
  std::string title;
  std::vector<std::vector<Cell>> header;  // rows of cells; spans add up to the column count
  std::vector<std::vector<Cell>> rows;    // one cell per column
  std::vector<bool> left_aligned;         // per column; numbers are right-aligned
  std::vector<bool> group_start;          // per column (or empty): a column group starts here
  std::vector<std::string> notes;

  std::string text() const;  // a title line, aligned columns, then the notes
};

Table calibrations_table(const Report& report);
Table robot_runs_table(const Report& report);  // one row per robot run
Table timing_table(const Report& report);      // where each daemon run's time went, one row per run
Table table3(const Report& report);            // one column pair (ours, paper) per verification
Table table4(const Report& report);            // one column group per measurement

}  // namespace handeye::report
