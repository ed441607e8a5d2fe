// The flight pictures (kinojgm/io/flight_svg.hpp, issue 15): the polytope slice
// against a brute-force grid membership check, well-formed SVG without non-finite
// numbers, the colour legend, the time-series panels, and the error paths.
#include <gtest/gtest.h>

#include <cctype>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "kinojgm/io/flight_svg.hpp"

namespace kinojgm {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Polytope box(const Vec3& lo, const Vec3& hi) { return Polytope::box(lo, hi); }

double signedArea(const std::vector<Vec2>& poly) {
  double a2 = 0.0;
  for (std::size_t k = 0; k < poly.size(); ++k) {
    const Vec2& p = poly[k];
    const Vec2& q = poly[(k + 1) % poly.size()];
    a2 += p.x() * q.y() - p.y() * q.x();
  }
  return 0.5 * a2;
}

/// Inside a counter-clockwise convex polygon (left of every edge).
bool insideConvex(const std::vector<Vec2>& poly, const Vec2& x) {
  if (poly.size() < 3) return false;
  for (std::size_t k = 0; k < poly.size(); ++k) {
    const Vec2 e = poly[(k + 1) % poly.size()] - poly[k];
    const Vec2 d = x - poly[k];
    if (e.x() * d.y() - e.y() * d.x() < 0.0) return false;
  }
  return true;
}

/// A tiny XML well-formedness check: balanced, properly nested tags, quoted
/// attributes, and no raw '<' or '&' (other than entities) in text. Returns "" if
/// well-formed, else what is wrong.
std::string xmlProblem(const std::string& s) {
  std::vector<std::string> open;
  std::size_t i = 0;
  int roots = 0;
  while (i < s.size()) {
    if (s[i] == '&') {
      const std::size_t semi = s.find(';', i);
      const std::string ent = semi == std::string::npos ? "" : s.substr(i, semi - i + 1);
      if (ent != "&lt;" && ent != "&gt;" && ent != "&amp;" && ent != "&quot;" && ent != "&apos;")
        return "bad entity at " + std::to_string(i);
      i = semi + 1;
      continue;
    }
    if (s[i] != '<') {
      ++i;
      continue;
    }
    if (s.compare(i, 2, "<?") == 0) {
      const std::size_t e = s.find("?>", i);
      if (e == std::string::npos) return "unterminated <?";
      i = e + 2;
      continue;
    }
    const bool closing = i + 1 < s.size() && s[i + 1] == '/';
    std::size_t j = i + (closing ? 2 : 1);
    std::string name;
    while (j < s.size() && (std::isalnum(static_cast<unsigned char>(s[j])) || s[j] == '-' || s[j] == ':'))
      name += s[j++];
    if (name.empty()) return "tag without a name at " + std::to_string(i);
    bool in_quote = false, self_closing = false;
    for (; j < s.size(); ++j) {
      if (s[j] == '"') in_quote = !in_quote;
      else if (!in_quote && s[j] == '<') return "'<' inside tag " + name;
      else if (!in_quote && s[j] == '>') break;
    }
    if (j >= s.size()) return "unterminated tag " + name;
    self_closing = s[j - 1] == '/';
    if (closing) {
      if (open.empty() || open.back() != name) return "unbalanced </" + name + ">";
      open.pop_back();
    } else if (!self_closing) {
      if (open.empty()) ++roots;
      open.push_back(name);
    } else if (open.empty()) {
      ++roots;
    }
    i = j + 1;
  }
  if (!open.empty()) return "unclosed <" + open.back() + ">";
  if (roots != 1) return "expected one root element, found " + std::to_string(roots);
  return "";
}

int count(const std::string& s, const std::string& what) {
  int n = 0;
  for (std::size_t i = s.find(what); i != std::string::npos; i = s.find(what, i + what.size())) ++n;
  return n;
}

bool hasNonFiniteText(const std::string& s) {
  std::string lower;
  for (const char c : s) lower += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return lower.find("nan") != std::string::npos || lower.find("inf") != std::string::npos;
}

/// The text between `<g id="ID"` and its closing "</g>" (groups are not nested here).
std::string group(const std::string& s, const std::string& id) {
  const std::size_t a = s.find("<g id=\"" + id + "\"");
  if (a == std::string::npos) return "";
  const std::size_t b = s.find("</g>", a);
  return s.substr(a, b - a);
}

/// A synthetic record: two trunks, a floor box, a map with floor and trunk voxels,
/// three replans with box corridors, and a flown path with errors 0.3, 0.1, 0.5, 0.9,
/// 0.4 m (and one sample with NaNs, which is skipped).
FlightRecord syntheticRecord() {
  FlightRecord r;
  r.name = "synthetic <flight> & \"test\"";
  r.bounds = Aabb{Vec3(-10, -10, 0), Vec3(10, 10, 4)};
  r.cylinders = {Cylinder{Vec2(2, 1), 0.4, 0.0, 4.0}, Cylinder{Vec2(-3, -2), 0.6, 0.0, 4.0}};
  r.boxes = {Box{Vec3(-10, -10, -0.1), Vec3(10, 10, 0.0)}, Box{Vec3(4, -6, 0), Vec3(5, -5, 2)}};
  r.start = Vec3(-8, -8, 1.5);
  r.goal = Vec3(8, 8, 1.5);
  r.map_resolution = 0.2;
  FlightMapSnapshot m;
  m.t = 1.0;
  for (double z = 0.1; z < 3.0; z += 0.2) m.occupied.push_back(Vec3(2.3, 1.1, z));
  m.occupied.push_back(Vec3(kNaN, 0, 1));
  r.maps.push_back(m);
  const double errors[] = {0.3, 0.1, kNaN, 0.5, 0.9, 0.4};
  for (int i = 0; i < 6; ++i) {
    FlightSample s;
    s.t = 0.05 * i;
    s.p = Vec3(-8 + i, -8 + 0.5 * i, 1.5);
    s.p_ref = s.p + Vec3(std::isnan(errors[i]) ? kNaN : errors[i], 0, 0);
    s.v = Vec3(1, 0.5, 0);
    s.e_f_true = Vec3(0, 2, 0);
    s.e_f_est = Vec3(0.1, 1.8, 0);
    r.samples.push_back(s);
  }
  for (int k = 0; k < 3; ++k) {
    FlightReplan rp;
    rp.t = 0.1 * k;
    rp.status = "Ok";
    rp.committed_route = {Vec3(-8 + k, -8, 1.5), Vec3(-6 + k, -7, 1.5), Vec3(-4 + k, -6, 1.5)};
    rp.corridor = {box(Vec3(-9 + k, -9, 0.5), Vec3(-6 + k, -6, 2.5)), box(Vec3(-6 + k, -8, 0.5), Vec3(-3 + k, -5, 2.5))};
    r.replans.push_back(rp);
  }
  Polytope bad = box(Vec3(0, 0, 0), Vec3(1, 1, 1));
  bad.b[0] = kNaN;
  r.replans.back().corridor.push_back(bad);
  return r;
}

TEST(XmlCheckOfTheseTests, FlagsUnbalancedUnclosedAndBadEntities) {
  EXPECT_EQ(xmlProblem("<?xml version=\"1.0\"?>\n<svg><g a=\"x>y\"><line/></g></svg>"), "");
  EXPECT_NE(xmlProblem("<svg><g></svg>"), "");
  EXPECT_NE(xmlProblem("<svg><g>"), "");
  EXPECT_NE(xmlProblem("<svg>a & b</svg>"), "");
  EXPECT_NE(xmlProblem("<svg/><svg/>"), "");
}

TEST(PolytopeSliceXY, BoxGivesItsRectangleBetweenItsFloorAndCeilingAndNothingOutside) {
  const Polytope p = box(Vec3(-1, -3, 0), Vec3(2, 4, 5));
  const std::vector<Vec2> s = polytopeSliceXY(p, 1.0);
  ASSERT_EQ(s.size(), 4u);
  EXPECT_NEAR(signedArea(s), 21.0, 1e-9);  // counter-clockwise, 3 x 7 m
  Vec2 lo(1e9, 1e9), hi(-1e9, -1e9);
  for (const Vec2& v : s) lo = lo.cwiseMin(v), hi = hi.cwiseMax(v);
  EXPECT_NEAR(lo.x(), -1.0, 1e-9);
  EXPECT_NEAR(lo.y(), -3.0, 1e-9);
  EXPECT_NEAR(hi.x(), 2.0, 1e-9);
  EXPECT_NEAR(hi.y(), 4.0, 1e-9);
  EXPECT_TRUE(polytopeSliceXY(p, 5.5).empty());
  EXPECT_TRUE(polytopeSliceXY(p, -0.1).empty());
}

TEST(PolytopeSliceXY, MatchesBruteForceGridMembershipOnRandomPolytopes) {
  std::mt19937 rng(15);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int nonempty = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const int faces = 4 + trial % 9;
    const Vec3 centre(u(rng), u(rng), u(rng));
    Polytope p;
    p.A.resize(faces + 6, 3);
    p.b.resize(faces + 6);
    for (int i = 0; i < faces; ++i) {
      const Vec3 a = Vec3(u(rng), u(rng), u(rng)).normalized();
      p.A.row(i) = a.transpose();
      p.b[i] = a.dot(centre) + 0.3 + 2.0 * std::abs(u(rng));
    }
    const Polytope bound = box(Vec3::Constant(-4), Vec3::Constant(4));  // keeps it bounded
    p.A.bottomRows(6) = bound.A;
    p.b.tail(6) = bound.b;
    const double z = centre.z() + 1.5 * u(rng);
    const std::vector<Vec2> s = polytopeSliceXY(p, z);
    if (!s.empty()) {
      ++nonempty;
      EXPECT_GT(signedArea(s), 0.0);
    }
    int mismatches = 0, checked = 0;
    for (double x = -5.0; x <= 5.0; x += 0.05)
      for (double y = -5.0; y <= 5.0; y += 0.05) {
        const Vec3 q(x, y, z);
        if (std::abs(p.maxViolation(q)) < 1e-6) continue;  // on a face: either answer is right
        ++checked;
        if (p.contains(q) != insideConvex(s, Vec2(x, y))) ++mismatches;
      }
    EXPECT_EQ(mismatches, 0) << "trial " << trial << ", " << checked << " grid points";
  }
  EXPECT_GT(nonempty, 20);
}

TEST(PolytopeSliceXY, NonFiniteOrMismatchedOrFlatPolytopeGivesNoPolygon) {
  Polytope p = box(Vec3(0, 0, 0), Vec3(1, 1, 1));
  EXPECT_FALSE(polytopeSliceXY(p, 0.5).empty());
  EXPECT_TRUE(polytopeSliceXY(p, kNaN).empty());
  Polytope nan_b = p;
  nan_b.b[2] = kNaN;
  EXPECT_TRUE(polytopeSliceXY(nan_b, 0.5).empty());
  Polytope inf_a = p;
  inf_a.A(1, 0) = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(polytopeSliceXY(inf_a, 0.5).empty());
  Polytope mismatched = p;
  mismatched.b.conservativeResize(5);
  EXPECT_TRUE(polytopeSliceXY(mismatched, 0.5).empty());
  EXPECT_TRUE(polytopeSliceXY(box(Vec3(0, 0, 0), Vec3(1, 0, 1)), 0.5).empty());  // zero width in y
}

TEST(ErrorColourScale, IsBlueAtZeroRedAtOneAndClampsOutside) {
  EXPECT_EQ(errorColourScale(0.0), "#2166ac");
  EXPECT_EQ(errorColourScale(1.0), "#d7191c");
  EXPECT_EQ(errorColourScale(-3.0), errorColourScale(0.0));
  EXPECT_EQ(errorColourScale(7.0), errorColourScale(1.0));
  EXPECT_EQ(errorColourScale(kNaN), errorColourScale(0.0));
  EXPECT_NE(errorColourScale(0.5), errorColourScale(0.0));
}

TEST(FlightTopViewSvg, IsWellFormedXmlWithoutNonFiniteNumbers) {
  const Result<std::string> svg = flightTopViewSvg(syntheticRecord());
  ASSERT_TRUE(svg.ok()) << svg.message();
  EXPECT_EQ(xmlProblem(*svg), "");
  EXPECT_FALSE(hasNonFiniteText(*svg));
  EXPECT_NE(svg->find("synthetic &lt;flight&gt; &amp; &quot;test&quot;"), std::string::npos);
  EXPECT_EQ(count(*svg, "<circle"), 4);  // two trunks, start, goal
  EXPECT_NE(svg->find("id=\"known-map\""), std::string::npos);
  EXPECT_EQ(count(group(*svg, "routes"), "<polyline"), 3);
  // Five samples with finite errors: four coloured segments.
  EXPECT_EQ(count(group(*svg, "flown-path"), "<line"), 4);
}

TEST(FlightTopViewSvg, KnownMapDrawsOneSquarePerColumnAboveTheFloor) {
  const Result<std::string> svg = flightTopViewSvg(syntheticRecord());
  ASSERT_TRUE(svg.ok()) << svg.message();
  const std::size_t a = svg->find("id=\"known-map\"");
  ASSERT_NE(a, std::string::npos);
  const std::string path = svg->substr(a, svg->find("/>", a) - a);
  EXPECT_EQ(count(path, "M"), 1);  // a column of voxels over one x-y cell
  FlightTopViewOptions no_map;
  no_map.draw_known_map = false;
  EXPECT_EQ(flightTopViewSvg(syntheticRecord(), no_map)->find("known-map"), std::string::npos);
}

TEST(FlightTopViewSvg, ColourScaleMapsMinAndMaxTrackingErrorToLegendEnds) {
  const Result<std::string> svg = flightTopViewSvg(syntheticRecord());
  ASSERT_TRUE(svg.ok()) << svg.message();
  EXPECT_NE(svg->find("id=\"legend-min\"") , std::string::npos);
  EXPECT_NE(svg->find(">0.10</text>", svg->find("id=\"legend-min\"")), std::string::npos);
  EXPECT_NE(svg->find(">0.90</text>", svg->find("id=\"legend-max\"")), std::string::npos);
  EXPECT_NE(svg->find("<stop offset=\"0.000\" stop-color=\"" + errorColourScale(0.0) + "\"/>"), std::string::npos);
  EXPECT_NE(svg->find("<stop offset=\"1.000\" stop-color=\"" + errorColourScale(1.0) + "\"/>"), std::string::npos);
  const std::string path = group(*svg, "flown-path");
  // Segment from the 0.1 m sample is the scale's low end, from the 0.9 m sample its high end.
  EXPECT_EQ(count(path, "stroke=\"" + errorColourScale(0.0) + "\""), 1);
  EXPECT_EQ(count(path, "stroke=\"" + errorColourScale(1.0) + "\""), 1);
  FlightTopViewOptions capped;
  capped.error_scale_max = 0.5;
  const Result<std::string> c = flightTopViewSvg(syntheticRecord(), capped);
  ASSERT_TRUE(c.ok());
  EXPECT_NE(c->find(">0.50</text>", c->find("id=\"legend-max\"")), std::string::npos);
  EXPECT_EQ(count(group(*c, "flown-path"), "stroke=\"" + errorColourScale(1.0) + "\""), 2);  // 0.5 and 0.9 m
}

TEST(FlightTopViewSvg, DrawsOneSlicePerFinitePolytopeOfAtMostMaxCorridorsReplans) {
  FlightTopViewOptions all;
  const Result<std::string> svg = flightTopViewSvg(syntheticRecord(), all);
  ASSERT_TRUE(svg.ok()) << svg.message();
  EXPECT_EQ(count(group(*svg, "corridors"), "<polygon"), 6);  // 3 replans x 2 boxes; the NaN one skipped
  FlightTopViewOptions two;
  two.max_corridors = 2;
  EXPECT_EQ(count(group(*flightTopViewSvg(syntheticRecord(), two), "corridors"), "<polygon"), 4);
  FlightTopViewOptions every_other;
  every_other.corridor_every = 2;
  EXPECT_EQ(count(group(*flightTopViewSvg(syntheticRecord(), every_other), "corridors"), "<polygon"), 4);
  FlightTopViewOptions above;
  above.slice_z = 3.0;  // above every corridor
  EXPECT_EQ(count(group(*flightTopViewSvg(syntheticRecord(), above), "corridors"), "<polygon"), 0);
}

TEST(FlightTopViewSvg, EmptyOrAllNonFiniteRecordOrBadOptionsIsInvalidArgument) {
  FlightRecord empty = syntheticRecord();
  empty.samples.clear();
  const Result<std::string> e = flightTopViewSvg(empty);
  EXPECT_EQ(e.status(), Status::kInvalidArgument);
  EXPECT_FALSE(e.message().empty());
  FlightRecord nans = syntheticRecord();
  for (FlightSample& s : nans.samples) s.p.x() = kNaN;
  EXPECT_EQ(flightTopViewSvg(nans).status(), Status::kInvalidArgument);
  FlightRecord bad_bounds = syntheticRecord();
  bad_bounds.bounds.max.x() = bad_bounds.bounds.min.x();
  EXPECT_EQ(flightTopViewSvg(bad_bounds).status(), Status::kInvalidArgument);
  FlightTopViewOptions bad;
  bad.pixels_per_metre = 0.0;
  EXPECT_EQ(flightTopViewSvg(syntheticRecord(), bad).status(), Status::kInvalidArgument);
  EXPECT_EQ(writeFlightTopViewSvg(empty, "/nonexistent-dir/x.svg").status(), Status::kInvalidArgument);
  EXPECT_EQ(writeFlightTopViewSvg(syntheticRecord(), "/nonexistent-dir/x.svg").status(), Status::kIoError);
}

std::vector<FlightLogSample> syntheticLog(int n) {
  std::vector<FlightLogSample> log(n);
  for (int i = 0; i < n; ++i) {
    FlightLogSample& s = log[i];
    s.t = 0.05 * i;
    s.p = Vec3(0.1 * i, 0, 1.5);
    s.p_ref = s.p + Vec3(0.02 * std::sin(0.1 * i), 0, 0);
    s.v = Vec3(2.0, 0.5 * std::cos(0.1 * i), 0);
    s.e_f_true = Vec3(0.0, 2.0, 0.25 * std::sin(0.2 * i));
    s.e_f_est = Vec3(0.125, 1.75, 0.0);
  }
  return log;
}

TEST(FlightTimeSeriesSvg, HasThreePanelsWithSixPlusOnePlusOnePolylines) {
  const Result<std::string> svg = flightTimeSeriesSvg(syntheticLog(200));
  ASSERT_TRUE(svg.ok()) << svg.message();
  EXPECT_EQ(xmlProblem(*svg), "");
  EXPECT_FALSE(hasNonFiniteText(*svg));
  EXPECT_EQ(count(*svg, "<polyline"), 8);
  EXPECT_EQ(count(group(*svg, "panel-disturbance"), "<polyline"), 6);
  EXPECT_EQ(count(group(*svg, "panel-disturbance"), "stroke-dasharray"), 6);  // 3 estimates + 3 legend swatches
  EXPECT_EQ(count(group(*svg, "panel-error"), "<polyline"), 1);
  EXPECT_EQ(count(group(*svg, "panel-speed"), "<polyline"), 1);
  EXPECT_NE(svg->find("m/s^2"), std::string::npos);
  EXPECT_NE(svg->find("position error [m]"), std::string::npos);
  EXPECT_NE(svg->find("speed [m/s]"), std::string::npos);
  EXPECT_NE(svg->find("t [s]"), std::string::npos);
}

TEST(FlightTimeSeriesSvg, SkipsNonFiniteSamplesAndWritesNoNanText) {
  std::vector<FlightLogSample> log = syntheticLog(50);
  log[10].t = kNaN;
  log[20].v.x() = kNaN;
  log[30].e_f_est.y() = std::numeric_limits<double>::infinity();
  log[40].p_ref.z() = kNaN;
  const Result<std::string> svg = flightTimeSeriesSvg(log);
  ASSERT_TRUE(svg.ok()) << svg.message();
  EXPECT_EQ(xmlProblem(*svg), "");
  EXPECT_FALSE(hasNonFiniteText(*svg));
  EXPECT_EQ(count(*svg, "<polyline"), 8);
}

TEST(FlightTimeSeriesSvg, RecordOverloadDividesForcesByMass) {
  const std::vector<FlightLogSample> log = syntheticLog(40);
  FlightRecord record;
  FlightResult result;
  result.log = log;
  const double mass = 2.0;
  for (const FlightLogSample& s : log) {
    FlightSample r;
    r.t = s.t;
    r.p = s.p;
    r.v = s.v;
    r.p_ref = s.p_ref;
    r.e_f_true = mass * s.e_f_true;
    r.e_f_est = mass * s.e_f_est;
    record.samples.push_back(r);
  }
  const Result<std::string> from_log = flightTimeSeriesSvg(log);
  const Result<std::string> from_record = flightTimeSeriesSvg(record, mass);
  const Result<std::string> from_result = flightTimeSeriesSvg(result);
  ASSERT_TRUE(from_log.ok() && from_record.ok() && from_result.ok());
  EXPECT_EQ(*from_log, *from_record);
  EXPECT_EQ(*from_log, *from_result);
  EXPECT_EQ(flightTimeSeriesSvg(record, 0.0).status(), Status::kInvalidArgument);
}

TEST(FlightTimeSeriesSvg, EmptyLogOrBadOptionsIsInvalidArgument) {
  const Result<std::string> e = flightTimeSeriesSvg(std::vector<FlightLogSample>{});
  EXPECT_EQ(e.status(), Status::kInvalidArgument);
  EXPECT_FALSE(e.message().empty());
  std::vector<FlightLogSample> all_nan = syntheticLog(3);
  for (FlightLogSample& s : all_nan) s.t = kNaN;
  EXPECT_EQ(flightTimeSeriesSvg(all_nan).status(), Status::kInvalidArgument);
  FlightTimeSeriesOptions bad;
  bad.max_points = 1;
  EXPECT_EQ(flightTimeSeriesSvg(syntheticLog(3), bad).status(), Status::kInvalidArgument);
  EXPECT_EQ(flightTimeSeriesSvg(FlightRecord{}, 1.0).status(), Status::kInvalidArgument);
}

TEST(FlightTimeSeriesSvg, SingleSampleStillGivesAValidDocument) {
  const Result<std::string> svg = flightTimeSeriesSvg(syntheticLog(1));
  ASSERT_TRUE(svg.ok()) << svg.message();
  EXPECT_EQ(xmlProblem(*svg), "");
  EXPECT_FALSE(hasNonFiniteText(*svg));
}

}  // namespace
}  // namespace kinojgm
