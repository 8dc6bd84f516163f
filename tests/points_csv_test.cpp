// The points CSV parser: the paper's Table 2 as shipped, and every kind of bad input with its location;
// parse_number, which it and the protocol, the Epson driver and its simulator read numbers with; and the
// Epson pose as text, read with it.

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "calib/points_csv.hpp"
#include "core/epson_pose.hpp"
#include "core/parse_number.hpp"
#include "tests/support/test_paths.hpp"

namespace handeye {
namespace {

constexpr const char* kHeader = "id,X,Y,Z,U,V,W,x,y,z\n";

std::string error_of(std::string_view text) {
  auto r = parse_points_csv(text, "pts.csv");
  EXPECT_FALSE(r.has_value());
  return r ? std::string() : r.error().message;
}

TEST(PointsCsv, ReadsTable2) {
  std::ifstream in(testing::kTestData + "/paper_table2.csv");
  std::stringstream text;
  text << in.rdbuf();
  auto r = parse_points_csv(text.str(), "paper_table2.csv");
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_EQ(r->size(), 18u);
  const Observation& first = r->front();
  EXPECT_EQ(first.id, "1");
  EXPECT_DOUBLE_EQ(first.pose.x_mm, -32.253);
  EXPECT_DOUBLE_EQ(first.pose.w_deg, 171.804);
  EXPECT_DOUBLE_EQ(first.p_sensor.z(), 85.4521);
  EXPECT_EQ(first.target, 0);
  EXPECT_DOUBLE_EQ(r->back().pose.v_deg, 8.266);
  EXPECT_DOUBLE_EQ((*r)[5].pose.w_deg, -179.790);
}

TEST(PointsCsv, CommentsBlankLinesCrlfSpacesAndTargetColumn) {
  auto r = parse_points_csv(
      "# made by hand\r\n\r\nid, X,Y,Z,U,V,W,x,y,z,target\r\n a ,1,2,3,4,5,6,7,8,9,1\r\n# "
      "mid\nb,+1,2e1,3,4,5,6,7,8,-9.5,0",
      "t.csv");
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_EQ(r->size(), 2u);
  EXPECT_EQ((*r)[0].id, "a");
  EXPECT_EQ((*r)[0].target, 1);
  EXPECT_DOUBLE_EQ((*r)[1].pose.y_mm, 20.0);
  EXPECT_DOUBLE_EQ((*r)[1].pose.x_mm, 1.0);
  EXPECT_DOUBLE_EQ((*r)[1].p_sensor.z(), -9.5);
}

TEST(PointsCsv, EmptyFile) {
  EXPECT_EQ(error_of(""), "pts.csv: no header line (empty file); expected 'id,X,Y,Z,U,V,W,x,y,z[,target]'");
  EXPECT_NE(error_of("# only a comment\n\n").find("no header line"), std::string::npos);
}

TEST(PointsCsv, HeaderOnly) {
  EXPECT_EQ(error_of(kHeader), "pts.csv: no captures after the header");
}

TEST(PointsCsv, WrongHeader) {
  EXPECT_EQ(error_of("# c\nid,X,Y,Z,U,V,W,x,z,y\n1,1,2,3,4,5,6,7,8,9\n"),
            "pts.csv:2: header is 'id,X,Y,Z,U,V,W,x,z,y'; expected 'id,X,Y,Z,U,V,W,x,y,z[,target]'");
  EXPECT_NE(error_of("id,X,Y,Z,U,V,W,x,y,z,weight\n1,1,2,3,4,5,6,7,8,9,1\n").find("pts.csv:1: header"),
            std::string::npos);
  EXPECT_NE(error_of("1,1,2,3,4,5,6,7,8,9\n").find("pts.csv:1: header"), std::string::npos);
}

TEST(PointsCsv, MissingColumn) {
  EXPECT_EQ(error_of(std::string(kHeader) + "1,1,2,3,4,5,6,7,8,9\n2,1,2,3,4,5,6,7,8\n"),
            "pts.csv:3: 9 fields, expected 10 ('id,X,Y,Z,U,V,W,x,y,z[,target]')");
}

TEST(PointsCsv, NotANumber) {
  EXPECT_EQ(error_of(std::string(kHeader) + "1,1,2,3,4.5.1,5,6,7,8,9\n"),
            "pts.csv:2: field 'U': expected a number, got '4.5.1'");
  EXPECT_EQ(error_of(std::string(kHeader) + "1,1,2,3,4,5,6,7,,9\n"),
            "pts.csv:2: field 'y': expected a number, got ''");
  EXPECT_EQ(error_of(std::string(kHeader) + "1,1,2,3,4,5,6,nan,8,9\n"),
            "pts.csv:2: field 'x': expected a number, got 'nan'");
  EXPECT_EQ(error_of(std::string(kHeader) + "1,1,2,3,4,5,6,7,8,9mm\n"),
            "pts.csv:2: field 'z': expected a number, got '9mm'");
  EXPECT_EQ(error_of(std::string(kHeader) + "1,+-1,2,3,4,5,6,7,8,9\n"),
            "pts.csv:2: field 'X': expected a number, got '+-1'");
  EXPECT_EQ(error_of(std::string(kHeader) + "1,1,2,3,4,5,6,7,8,+\n"),
            "pts.csv:2: field 'z': expected a number, got '+'");
}

TEST(PointsCsv, BadTarget) {
  EXPECT_EQ(error_of("id,X,Y,Z,U,V,W,x,y,z,target\n1,1,2,3,4,5,6,7,8,9,-1\n"),
            "pts.csv:2: field 'target': expected a whole number in [0, 99], got '-1'");
  EXPECT_NE(error_of("id,X,Y,Z,U,V,W,x,y,z,target\n1,1,2,3,4,5,6,7,8,9,0.5\n").find("field 'target'"),
            std::string::npos);
}

// The target index and the capture count size the solver's matrices: a target of 2e9 asked handeye solve
// for gigabytes (std::bad_alloc), 1e9 took 4 GB.
TEST(PointsCsv, TargetAndCaptureCountAreBounded) {
  const std::string targets = "id,X,Y,Z,U,V,W,x,y,z,target\n";
  EXPECT_EQ(error_of(targets + "1,1,2,3,4,5,6,7,8,9,2000000000\n"),
            "pts.csv:2: field 'target': expected a whole number in [0, 99], got '2000000000'");
  EXPECT_EQ(error_of(targets + "1,1,2,3,4,5,6,7,8,9,100\n"),
            "pts.csv:2: field 'target': expected a whole number in [0, 99], got '100'");
  EXPECT_TRUE(parse_points_csv(targets + "1,1,2,3,4,5,6,7,8,9,99\n", "t.csv"));

  std::string many = kHeader;
  for (int i = 1; i <= 10001; ++i) many += std::to_string(i) + ",1,2,3,4,5,6,7,8,9\n";
  EXPECT_EQ(error_of(many), "pts.csv:10002: more than 10000 captures, the most a points CSV may hold");
  many.resize(many.rfind("10001,"));
  auto r = parse_points_csv(many, "t.csv");
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->size(), 10000u);
}

TEST(PointsCsv, DuplicateAndEmptyId) {
  EXPECT_EQ(error_of(std::string(kHeader) + "7,1,2,3,4,5,6,7,8,9\n# c\n7,1,2,3,4,5,6,7,8,9\n"),
            "pts.csv:4: field 'id': '7' already used on line 2");
  EXPECT_EQ(error_of(std::string(kHeader) + ",1,2,3,4,5,6,7,8,9\n"), "pts.csv:2: field 'id' is empty");
}

TEST(ParseNumber, TheWholeStringOrNothing) {
  EXPECT_EQ(parse_number<int>("517"), 517);
  EXPECT_EQ(parse_number<int>("0517"), 517);
  EXPECT_EQ(parse_number<int>("-18"), -18);
  EXPECT_EQ(parse_number<double>("2e1"), 20.0);
  EXPECT_EQ(parse_number<double>("-9.5"), -9.5);
  for (const char* bad : {"18a", "18 ", " 18", "1.5", "0x12", "1e2", "--1", "a"})
    EXPECT_EQ(parse_number<int>(bad), std::nullopt) << bad;
  for (const char* bad : {"4.5.1", "9mm", "1,5", " 1", "1 ", "."})
    EXPECT_EQ(parse_number<double>(bad), std::nullopt) << bad;
}

TEST(ParseNumber, EmptyIsNoNumber) {
  EXPECT_EQ(parse_number<int>(""), std::nullopt);
  EXPECT_EQ(parse_number<double>(""), std::nullopt);
  EXPECT_EQ(parse_number<int>("", LeadingPlus::accepted), std::nullopt);
  EXPECT_EQ(parse_number<double>(std::string_view()), std::nullopt);
}

TEST(ParseNumber, LeadingPlusOnlyWhereAccepted) {
  EXPECT_EQ(parse_number<int>("+18"), std::nullopt);
  EXPECT_EQ(parse_number<double>("+1"), std::nullopt);
  EXPECT_EQ(parse_number<int>("+18", LeadingPlus::accepted), 18);
  EXPECT_EQ(parse_number<double>("+1.5", LeadingPlus::accepted), 1.5);
  EXPECT_EQ(parse_number<int>("-18", LeadingPlus::accepted), -18);
  for (const char* bad : {"+", "+-1", "++1", "+ 1"}) {
    EXPECT_EQ(parse_number<int>(bad, LeadingPlus::accepted), std::nullopt) << bad;
    EXPECT_EQ(parse_number<double>(bad, LeadingPlus::accepted), std::nullopt) << bad;
  }
}

TEST(ParseNumber, OutOfRangeIsNoNumber) {
  EXPECT_EQ(parse_number<int>("2147483647"), 2147483647);
  EXPECT_EQ(parse_number<int>("2147483648"), std::nullopt);
  EXPECT_EQ(parse_number<int>("99999999999999999999"), std::nullopt);
  EXPECT_EQ(parse_number<unsigned>("4294967295"), 4294967295u);
  EXPECT_EQ(parse_number<unsigned>("4294967296"), std::nullopt);
  EXPECT_EQ(parse_number<unsigned>("-1"), std::nullopt);
  EXPECT_EQ(parse_number<double>("1e999"), std::nullopt);
  EXPECT_EQ(parse_number<double>("-1e999"), std::nullopt);
}

// from_chars' own words for the non-finite values: callers that need a finite number check for one.
TEST(ParseNumber, InfinityAndNanAreNumbers) {
  EXPECT_EQ(parse_number<double>("inf"), INFINITY);
  EXPECT_TRUE(std::isnan(parse_number<double>("nan").value_or(0.0)));
  EXPECT_EQ(parse_number<int>("inf"), std::nullopt);
}

// The pose server's POSE reply after its first word: a NaN or infinite coordinate is no pose (it reached
// the solver as a flange pose: parse_number reads "nan" as a number).
TEST(EpsonPoseText, SixFiniteNumbers) {
  const std::optional<EpsonPose> p = parse_epson_pose("-32.2530 367.4530,506.0160  89.6210 2.3820 171.8040");
  ASSERT_TRUE(p);
  EXPECT_EQ(p->x_mm, -32.253);
  EXPECT_EQ(p->y_mm, 367.453);
  EXPECT_EQ(p->w_deg, 171.804);
  for (const char* bad : {"1 2 3 4 5 nan", "1 2 3 4 5 inf", "1 2 3 4 5 -inf", "1 2 3 4 5", "1 2 3 4 5 6 7",
                          "1 2 3 4 5 6x", "", "1 2 3 4 5 1e999", "+1 2 3 4 5 6"})
    EXPECT_FALSE(parse_epson_pose(bad).has_value()) << bad;
}

}  // namespace
}  // namespace handeye
