#include "calib/points_csv.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <string>

#include "core/parse_number.hpp"

namespace handeye {
namespace {

constexpr std::array<std::string_view, 10> kColumns = {"id", "X", "Y", "Z", "U", "V", "W", "x", "y", "z"};
constexpr std::string_view kTargetColumn = "target";
constexpr std::string_view kHeader = "id,X,Y,Z,U,V,W,x,y,z[,target]";

// The solver's dense matrices grow with captures times targets (3 rows per capture, 3 unknowns per
// target), so both are bounded well past any calibration's (a run plans at most 500 poses; the paper uses
// one target): 10,000 captures of 100 targets keep them under 100 MB, where a target of 2e9 asked for 8 GB.
constexpr size_t kMaxCaptures = 10000;
constexpr int kMaxTarget = 99;

std::string_view trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t\r");
  if (first == std::string_view::npos) return {};
  return s.substr(first, s.find_last_not_of(" \t\r") - first + 1);
}

size_t field_count(std::string_view line) {
  return static_cast<size_t>(std::count(line.begin(), line.end(), ',')) + 1;
}

// Callers check field_count() first: a line of a million commas must not become a million fields.
std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> fields;
  size_t start = 0;
  while (true) {
    const size_t comma = line.find(',', start);
    fields.push_back(trim(line.substr(start, comma - start)));
    if (comma == std::string_view::npos) return fields;
    start = comma + 1;
  }
}

class Parser {
 public:
  explicit Parser(std::string_view source) : source_(source) {}

  Result<std::vector<Observation>> run(std::string_view text) {
    bool header_seen = false;
    for (size_t pos = 0; pos < text.size(); ++line_) {
      const size_t eol = text.find('\n', pos);
      const std::string_view line = trim(text.substr(pos, eol - pos));
      pos = eol == std::string_view::npos ? text.size() : eol + 1;
      if (line.empty() || line.starts_with('#')) continue;
      Result<void> ok = header_seen ? row(line) : header(line);
      if (!ok) return std::unexpected(ok.error());
      header_seen = true;
    }
    if (!header_seen)
      return fail(ErrorKind::invalid,
                  fmt::format("{}: no header line (empty file); expected '{}'", source_, kHeader));
    if (out_.empty())
      return fail(ErrorKind::invalid, fmt::format("{}: no captures after the header", source_));
    return std::move(out_);
  }

 private:
  std::unexpected<Error> error(std::string_view what) const {
    return fail(ErrorKind::invalid, fmt::format("{}:{}: {}", source_, line_, what));
  }

  Result<void> header(std::string_view line) {
    const size_t count = field_count(line);
    const std::vector<std::string_view> names =
        count <= kColumns.size() + 1 ? split(line) : std::vector<std::string_view>{};
    const bool base_ok =
        names.size() >= kColumns.size() && std::equal(kColumns.begin(), kColumns.end(), names.begin());
    has_target_ = names.size() == kColumns.size() + 1 && names.back() == kTargetColumn;
    if (!base_ok || (names.size() != kColumns.size() && !has_target_))
      return error(fmt::format("header is '{}'; expected '{}'", line, kHeader));
    columns_ = names.size();
    return {};
  }

  Result<void> row(std::string_view line) {
    if (out_.size() == kMaxCaptures)
      return error(fmt::format("more than {} captures, the most a points CSV may hold", kMaxCaptures));
    if (const size_t count = field_count(line); count != columns_)
      return error(fmt::format("{} fields, expected {} ('{}')", count, columns_, kHeader));
    const std::vector<std::string_view> f = split(line);
    Observation o;
    o.id = std::string(f[0]);
    if (o.id.empty()) return error("field 'id' is empty");
    if (auto [it, inserted] = first_line_.try_emplace(o.id, line_); !inserted)
      return error(fmt::format("field 'id': '{}' already used on line {}", o.id, it->second));
    double v[9];
    for (size_t j = 1; j < kColumns.size(); ++j) {
      const std::optional<double> x = parse_number<double>(f[j], LeadingPlus::accepted);
      if (!x || !std::isfinite(*x))
        return error(fmt::format("field '{}': expected a number, got '{}'", kColumns[j], f[j]));
      v[j - 1] = *x;
    }
    o.pose = EpsonPose{v[0], v[1], v[2], v[3], v[4], v[5]};
    o.p_sensor = Eigen::Vector3d(v[6], v[7], v[8]);
    if (has_target_) {
      const std::optional<int> target = parse_number<int>(f.back(), LeadingPlus::accepted);
      if (!target || *target < 0 || *target > kMaxTarget)
        return error(fmt::format("field 'target': expected a whole number in [0, {}], got '{}'", kMaxTarget,
                                 f.back()));
      o.target = *target;
    }
    out_.push_back(std::move(o));
    return {};
  }

  std::string_view source_;
  size_t line_ = 1;
  size_t columns_ = 0;
  bool has_target_ = false;
  std::map<std::string, size_t> first_line_;
  std::vector<Observation> out_;
};

}  // namespace

Result<std::vector<Observation>> parse_points_csv(std::string_view text, std::string_view source) {
  return Parser(source).run(text);
}

}  // namespace handeye
