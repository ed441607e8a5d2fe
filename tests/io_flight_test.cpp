// FlightRecord, FLIGHT.json and the flight viewer page (kinojgm/io/flight_*.hpp), and
// the kinojgm-view tool's error path.
#include <gtest/gtest.h>

#include <cstdio>
#include <nlohmann/json.hpp>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "kinojgm/io/flight_html.hpp"
#include "kinojgm/io/flight_json.hpp"
#include "kinojgm/io/polytope_mesh.hpp"

namespace kinojgm {
namespace {

namespace fs = std::filesystem;

Polytope cube(const Vec3& lo, const Vec3& hi) { return Polytope::box(lo, hi); }

FlightRecord sampleRecord() {
  FlightRecord r;
  r.name = "test \"flight\" </script>";
  r.bounds = Aabb{Vec3(-5, -5, 0), Vec3(5, 5, 4)};
  r.floor_z = 0.0;
  r.cylinders = {Cylinder{Vec2(1.25, -2.5), 0.4, 0.0, 4.0}, Cylinder{Vec2(-3, 2), 0.7, 0.5, 3.0}};
  r.boxes = {Box{Vec3(-5, -5, -1), Vec3(5, 5, 0)}, Box{Vec3(2, 2, 0), Vec3(3, 2.5, 1.5)}};
  r.start = Vec3(-4, -4, 1.5);
  r.goal = Vec3(4, 4, 2.0);
  r.disturbance = "wind [0, 2, 0] m/s^2";
  r.map_resolution = 0.1;
  for (int k = 0; k < 40; ++k) {
    FlightSample s;
    s.t = 0.05 * k;
    s.p = Vec3(-4 + 0.1 * k, -4 + 0.1 * k, 1.5 + 0.01 * k);
    s.v = Vec3(2, 2, 0.2);
    s.q = Quat(Eigen::AngleAxisd(0.01 * k, Vec3::UnitZ()));
    s.p_ref = s.p + Vec3(0.01, -0.02, 0.0);
    s.tracking_error = 0.1 / 3.0;
    s.e_f_true = Vec3(0.1, 1.4, -0.05);
    s.e_f_est = Vec3(0.12, 1.3, -0.04);
    s.compute = {{"search", 0.0123}, {"mpc", 1.0 / 3.0 * 0.01}};
    s.status = k % 7 == 0 ? "escape" : "Ok";
    r.samples.push_back(s);
  }
  for (int k = 0; k < 3; ++k) {
    FlightReplan rp;
    rp.t = 0.5 * k;
    rp.status = k == 2 ? "NoPath" : "Ok";
    rp.global_route = {Vec3(0, 0, 1), Vec3(1, 1, 1), Vec3(2, 2, 1.5)};
    rp.whole_route = {Vec3(0, 0, 1), Vec3(1, 1.5, 1)};
    rp.committed_route = {Vec3(0, 0, 1), Vec3(0.5, 0.7, 1)};
    rp.safe_route = {Vec3(0.5, 0.7, 1), Vec3(0.6, 0.8, 1)};
    rp.corridor = {cube(Vec3(-1, -1, 0.5), Vec3(1, 1, 1.5)), cube(Vec3(0, 0, 0.5), Vec3(2, 2, 2))};
    r.replans.push_back(rp);
  }
  for (int k = 0; k < 2; ++k) {
    FlightMapSnapshot m;
    m.t = 1.0 * k;
    m.occupied = {Vec3(0.05, 0.15, 0.25), Vec3(-0.05, -1.35, 2.95), Vec3(1.25 + 0.1 * k, 0.05, 0.05)};
    r.maps.push_back(m);
  }
  return r;
}

std::string tempPath(const std::string& name) {
  return (fs::temp_directory_path() / ("kinojgm_io_flight_" + std::to_string(::getpid()) + "_" + name)).string();
}

#ifdef KINOJGM_VIEW_EXE
std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void spit(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}
#endif

TEST(FlightJson, RoundTripKeepsEveryField) {
  const FlightRecord a = sampleRecord();
  const std::string path = tempPath("roundtrip.json");
  ASSERT_TRUE(writeFlightJson(a, path));
  FlightRecord b;
  const Check c = readFlightJson(path, &b);
  ASSERT_TRUE(c) << c;
  fs::remove(path);

  EXPECT_EQ(b.name, a.name);
  EXPECT_EQ(b.disturbance, a.disturbance);
  EXPECT_EQ(b.bounds.min, a.bounds.min);
  EXPECT_EQ(b.bounds.max, a.bounds.max);
  EXPECT_EQ(b.floor_z, a.floor_z);
  EXPECT_EQ(b.start, a.start);
  EXPECT_EQ(b.goal, a.goal);
  EXPECT_EQ(b.map_resolution, a.map_resolution);
  ASSERT_EQ(b.cylinders.size(), a.cylinders.size());
  for (std::size_t i = 0; i < a.cylinders.size(); ++i) {
    EXPECT_EQ(b.cylinders[i].center_xy, a.cylinders[i].center_xy);
    EXPECT_EQ(b.cylinders[i].radius, a.cylinders[i].radius);
    EXPECT_EQ(b.cylinders[i].z_min, a.cylinders[i].z_min);
    EXPECT_EQ(b.cylinders[i].z_max, a.cylinders[i].z_max);
  }
  ASSERT_EQ(b.boxes.size(), a.boxes.size());
  EXPECT_EQ(b.boxes[1].min, a.boxes[1].min);
  EXPECT_EQ(b.boxes[1].max, a.boxes[1].max);
  ASSERT_EQ(b.samples.size(), a.samples.size());
  for (std::size_t i = 0; i < a.samples.size(); ++i) {
    const FlightSample& x = a.samples[i];
    const FlightSample& y = b.samples[i];
    // Doubles survive bit for bit (nlohmann-json writes the shortest round-trip form).
    EXPECT_EQ(y.t, x.t);
    EXPECT_EQ(y.p, x.p);
    EXPECT_EQ(y.v, x.v);
    EXPECT_EQ(y.q.coeffs(), x.q.coeffs());
    EXPECT_EQ(y.p_ref, x.p_ref);
    EXPECT_EQ(y.tracking_error, x.tracking_error);
    EXPECT_EQ(y.e_f_true, x.e_f_true);
    EXPECT_EQ(y.e_f_est, x.e_f_est);
    EXPECT_EQ(y.status, x.status);
    ASSERT_EQ(y.compute.size(), x.compute.size());
    for (std::size_t k = 0; k < x.compute.size(); ++k) {
      EXPECT_EQ(y.compute[k].name, x.compute[k].name);
      EXPECT_EQ(y.compute[k].seconds, x.compute[k].seconds);
    }
  }
  ASSERT_EQ(b.replans.size(), a.replans.size());
  for (std::size_t i = 0; i < a.replans.size(); ++i) {
    EXPECT_EQ(b.replans[i].t, a.replans[i].t);
    EXPECT_EQ(b.replans[i].status, a.replans[i].status);
    EXPECT_EQ(b.replans[i].global_route, a.replans[i].global_route);
    EXPECT_EQ(b.replans[i].whole_route, a.replans[i].whole_route);
    EXPECT_EQ(b.replans[i].committed_route, a.replans[i].committed_route);
    EXPECT_EQ(b.replans[i].safe_route, a.replans[i].safe_route);
    ASSERT_EQ(b.replans[i].corridor.size(), a.replans[i].corridor.size());
    for (std::size_t k = 0; k < a.replans[i].corridor.size(); ++k) {
      EXPECT_EQ(b.replans[i].corridor[k].A, a.replans[i].corridor[k].A);
      EXPECT_EQ(b.replans[i].corridor[k].b, a.replans[i].corridor[k].b);
    }
  }
  ASSERT_EQ(b.maps.size(), a.maps.size());
  for (std::size_t i = 0; i < a.maps.size(); ++i) {
    EXPECT_EQ(b.maps[i].t, a.maps[i].t);
    ASSERT_EQ(b.maps[i].occupied.size(), a.maps[i].occupied.size());
    for (std::size_t k = 0; k < a.maps[i].occupied.size(); ++k)
      EXPECT_LT((b.maps[i].occupied[k] - a.maps[i].occupied[k]).norm(), 1e-12) << "map " << i << " voxel " << k;
  }
}

TEST(FlightJson, EveryTruncationIsAParseErrorAndLeavesTheRecordAlone) {
  const Result<std::string> text = flightJson(sampleRecord());
  ASSERT_TRUE(text);
  FlightRecord untouched;
  untouched.name = "untouched";
  // Every prefix of a valid document, at a spread of lengths, is rejected.
  for (std::size_t n = 0; n < text->size(); n += 1 + text->size() / 97) {
    FlightRecord r = untouched;
    const Check c = parseFlightJson(text->substr(0, n), &r);
    ASSERT_FALSE(c) << "prefix of " << n << " bytes was accepted";
    EXPECT_EQ(c.status(), Status::kParseError) << n;
    EXPECT_FALSE(c.message().empty());
    EXPECT_EQ(r.name, "untouched");
  }
}

TEST(FlightJson, WrongMemberIsNamedInTheMessage) {
  FlightRecord r;
  const std::string base = R"({"format":"kinojgm-flight","version":1,"world":{"bounds":{"min":[0,0,0],"max":[1,1,1]}},)";
  Check c = parseFlightJson(base + R"("samples":[{"t":0,"p":[0,0,0]},{"t":1,"p":[0,0]}]})", &r);
  ASSERT_FALSE(c);
  EXPECT_EQ(c.status(), Status::kParseError);
  EXPECT_NE(c.message().find("samples[1].p"), std::string::npos) << c;

  c = parseFlightJson(base + R"("replans":[{"t":0,"corridor":[{"A":[[1,0,0]],"b":[1,2]}]}]})", &r);
  ASSERT_FALSE(c);
  EXPECT_NE(c.message().find("replans[0].corridor[0]"), std::string::npos) << c;

  c = parseFlightJson(base + R"("maps":[{"t":0,"voxels":[1,2]}]})", &r);
  ASSERT_FALSE(c);
  EXPECT_NE(c.message().find("maps[0].voxels"), std::string::npos) << c;

  c = parseFlightJson(base + R"("samples":[{"t":1,"p":[0,0,0]},{"t":0,"p":[0,0,0]}]})", &r);
  ASSERT_FALSE(c);
  EXPECT_EQ(c.status(), Status::kInvalidArgument);
  EXPECT_NE(c.message().find("samples[1].t decreases"), std::string::npos) << c;
}

TEST(FlightJson, OtherFormatsAndNewerVersionsAreRejected) {
  FlightRecord r;
  Check c = parseFlightJson(R"({"format":"something-else","version":1})", &r);
  ASSERT_FALSE(c);
  EXPECT_NE(c.message().find("format"), std::string::npos) << c;
  c = parseFlightJson(R"({"format":"kinojgm-flight","version":2,"world":{"bounds":{"min":[0,0,0],"max":[1,1,1]}}})", &r);
  ASSERT_FALSE(c);
  EXPECT_NE(c.message().find("version"), std::string::npos) << c;
  c = parseFlightJson("[1, 2, 3]", &r);
  ASSERT_FALSE(c);
  c = parseFlightJson("{\"format\": \"kinojgm-flight\", \"version\": 1, \"world\": 5}", &r);
  ASSERT_FALSE(c);
  EXPECT_NE(c.message().find("world"), std::string::npos) << c;
}

TEST(FlightJson, MinimalDocumentGetsTheDocumentedDefaults) {
  FlightRecord r;
  const Check c = parseFlightJson(
      R"({"format":"kinojgm-flight","version":1,"world":{"bounds":{"min":[0,0,-1],"max":[1,1,1]}},)"
      R"("samples":[{"t":0,"p":[1,2,3]}],"future_member":{"ignored":true}})",
      &r);
  ASSERT_TRUE(c) << c;
  EXPECT_EQ(r.floor_z, -1.0);
  EXPECT_EQ(r.map_resolution, 0.1);
  ASSERT_EQ(r.samples.size(), 1u);
  EXPECT_EQ(r.samples[0].p, Vec3(1, 2, 3));
  EXPECT_TRUE(r.samples[0].q.coeffs().isApprox(Quat::Identity().coeffs()));
}

TEST(FlightJson, WritersRefuseToReplaceADeviceOrALink) {
  FlightRecord r;
  FlightSample s;
  r.samples.push_back(s);
  // /dev/null is a character device: a temporary + rename would make it a regular file.
  const Check dev = writeFlightJson(r, "/dev/null");
  EXPECT_EQ(dev.status(), Status::kIoError);
  EXPECT_NE(dev.message().find("not a regular file"), std::string::npos) << dev.message();
  EXPECT_TRUE(std::filesystem::is_character_file("/dev/null"));
  const std::string target = ::testing::TempDir() + "kinojgm_flight_link_target.json";
  const std::string link = ::testing::TempDir() + "kinojgm_flight_link.json";
  std::remove(link.c_str());
  ASSERT_TRUE(writeFlightJson(r, target));
  std::error_code ec;
  std::filesystem::create_symlink(target, link, ec);
  ASSERT_FALSE(ec) << ec.message();
  EXPECT_EQ(writeFlightJson(r, link).status(), Status::kIoError);
  EXPECT_TRUE(std::filesystem::is_symlink(std::filesystem::symlink_status(link)));
  std::remove(link.c_str());
  std::remove(target.c_str());
}

TEST(FlightJson, MissingFileIsAnIoErrorNamingThePath) {
  FlightRecord r;
  const Check c = readFlightJson("/nonexistent/dir/FLIGHT.json", &r);
  ASSERT_FALSE(c);
  EXPECT_EQ(c.status(), Status::kIoError);
  EXPECT_NE(c.message().find("/nonexistent/dir/FLIGHT.json"), std::string::npos) << c;
}

TEST(FlightRecord, ValidateNamesTheOffendingField) {
  FlightRecord r = sampleRecord();
  EXPECT_TRUE(r.validate());
  r.replans[1].corridor[0].b.resize(3);
  Check c = r.validate();
  ASSERT_FALSE(c);
  EXPECT_NE(c.message().find("replans[1].corridor[0]"), std::string::npos) << c;
  r = sampleRecord();
  r.samples[4].v.x() = std::nan("");
  c = r.validate();
  ASSERT_FALSE(c);
  EXPECT_NE(c.message().find("samples[4]"), std::string::npos) << c;
  EXPECT_FALSE(writeFlightJson(r, tempPath("never.json")));
  EXPECT_FALSE(fs::exists(tempPath("never.json")));
}

TEST(PolytopeMesh, UnitCubeHasEightVerticesAndTwelveOutwardTriangles) {
  const PolytopeMesh m = polytopeMesh(cube(Vec3::Zero(), Vec3::Ones()));
  ASSERT_EQ(m.vertices.size(), 8u);
  ASSERT_EQ(m.triangles.size(), 12u);
  const Vec3 centre = Vec3::Constant(0.5);
  double area = 0.0;
  for (const auto& t : m.triangles) {
    const Vec3 a = m.vertices[t[0]], b = m.vertices[t[1]], c = m.vertices[t[2]];
    const Vec3 n = (b - a).cross(c - a);
    area += 0.5 * n.norm();
    EXPECT_GT(n.dot((a + b + c) / 3.0 - centre), 0.0) << "a triangle faces inwards";
  }
  EXPECT_NEAR(area, 6.0, 1e-12);
}

TEST(PolytopeMesh, ObliqueCutGivesASeventhFaceAndUnboundedGivesNothing) {
  Polytope p = cube(Vec3::Zero(), Vec3::Ones());
  p.A.conservativeResize(7, 3);
  p.b.conservativeResize(7);
  p.A.row(6) = Vec3(1, 1, 1).normalized().transpose();
  p.b[6] = 2.5 / std::sqrt(3.0);  // x + y + z <= 2.5 cuts off the corner (1,1,1)
  const PolytopeMesh m = polytopeMesh(p);
  EXPECT_EQ(m.vertices.size(), 10u);  // 7 corners kept + 3 on the cut
  EXPECT_EQ(m.triangles.size(), 16u); // 3 squares + 3 pentagons + 1 triangle
  Polytope half;
  half.A = Vec3::UnitZ().transpose();
  half.b = Eigen::VectorXd::Ones(1);
  EXPECT_TRUE(polytopeMesh(half).triangles.empty());
}

TEST(FlightHtml, PageIsSelfContainedWithTheDataInside) {
  if (!flightViewerAvailable()) GTEST_SKIP() << "built without the viewer (KINOJGM_VIEWER=OFF)";
  const Result<std::string> html = flightHtml(sampleRecord());
  ASSERT_TRUE(html) << html;
  EXPECT_EQ(html->find("@KV_"), std::string::npos) << "a template placeholder was left";
  EXPECT_EQ(html->find("<script src"), std::string::npos);
  EXPECT_NE(html->find("id=\"kv-three\""), std::string::npos);
  EXPECT_NE(html->find("OrbitControls"), std::string::npos);
  // The record's name holds "</script>": it must not end a script element early.
  EXPECT_EQ(html->find("</script>\""), std::string::npos);
  EXPECT_NE(html->find("test &quot;flight&quot; &lt;/script&gt;"), std::string::npos);
  EXPECT_NE(html->find("\"count\":40"), std::string::npos);
}

// The JSON the page parses (the content of its kv-data script element).
std::string embeddedData(const std::string& html) {
  const std::string open = "<script type=\"application/json\" id=\"kv-data\">";
  const std::size_t a = html.find(open);
  if (a == std::string::npos) return {};
  const std::size_t b = html.find("</script>", a);
  return html.substr(a + open.size(), b - a - open.size());
}

TEST(FlightHtml, EmbeddedDataAreValidJsonForFullAndMinimalRecords) {
  if (!flightViewerAvailable()) GTEST_SKIP() << "built without the viewer (KINOJGM_VIEWER=OFF)";
  FlightRecord minimal;
  FlightSample s;
  minimal.samples = {s};  // no compute stages, no replans, no maps
  FlightRecord empty;     // not even a sample
  for (const FlightRecord* r : {&minimal, &empty}) {
    const Result<std::string> html = flightHtml(*r);
    ASSERT_TRUE(html) << html;
    EXPECT_TRUE(nlohmann::json::accept(embeddedData(*html))) << embeddedData(*html).substr(0, 2000);
  }
  const Result<std::string> full = flightHtml(sampleRecord());
  ASSERT_TRUE(full);
  const nlohmann::json d = nlohmann::json::parse(embeddedData(*full));
  EXPECT_EQ(d["samples"]["t"].size(), 40u);
  EXPECT_EQ(d["samples"]["compute"].size(), 80u);  // 2 stages per sample
  EXPECT_EQ(d["replans"]["list"].size(), 3u);
  EXPECT_EQ(d["replans"]["list"][0]["corridor"][0]["f"].size(), 36u);  // a box: 12 triangles
  EXPECT_EQ(d["maps"]["list"].size(), 2u);
}

TEST(FlightHtml, MapBudgetThinsSnapshotsNotTheRecord) {
  if (!flightViewerAvailable()) GTEST_SKIP() << "built without the viewer (KINOJGM_VIEWER=OFF)";
  FlightRecord r = sampleRecord();
  r.maps.clear();
  for (int k = 0; k < 64; ++k) {
    FlightMapSnapshot m;
    m.t = 0.03 * k;
    for (int i = 0; i < 2000; ++i) m.occupied.push_back(Vec3(0.1 * (i % 50) + 0.1 * k + 0.05, 0.1 * (i / 50) + 0.05, 0.05));
    r.maps.push_back(m);
  }
  ViewerOptions all;
  all.max_map_bytes = 100000000;
  ViewerOptions tight;
  tight.max_map_bytes = 20000;
  const Result<std::string> big = flightHtml(r, all);
  const Result<std::string> small = flightHtml(r, tight);
  ASSERT_TRUE(big);
  ASSERT_TRUE(small);
  EXPECT_NE(big->find("\"count\":64,\"shown\":64"), std::string::npos);
  EXPECT_EQ(small->find("\"count\":64,\"shown\":64"), std::string::npos);
  EXPECT_LT(small->size(), big->size());
  EXPECT_EQ(r.maps.size(), 64u);
}

TEST(FlightHtml, InvalidOptionsAreRejected) {
  ViewerOptions o;
  o.max_samples = 1;
  const Check c = writeFlightHtml(sampleRecord(), tempPath("never.html"), o);
  ASSERT_FALSE(c);
  EXPECT_EQ(c.status(), Status::kInvalidArgument);
  EXPECT_NE(c.message().find("max_samples"), std::string::npos);
  EXPECT_FALSE(fs::exists(tempPath("never.html")));
}

#ifdef KINOJGM_VIEW_EXE
// Runs kinojgm-view with `args`; returns its exit status and its stderr in *err.
int runView(const std::string& args, std::string* err) {
  const std::string err_path = tempPath("view_stderr.txt");
  const int rc = std::system((std::string("'") + KINOJGM_VIEW_EXE + "' " + args + " >/dev/null 2>'" + err_path + "'").c_str());
  *err = slurp(err_path);
  fs::remove(err_path);
  return rc;
}

TEST(KinojgmView, TruncatedOrMalformedFlightGivesAnErrorAndNoOutputFile) {
  const Result<std::string> text = flightJson(sampleRecord());
  ASSERT_TRUE(text);
  const std::string in = tempPath("bad.json");
  const std::string out = tempPath("bad.html");
  const std::string cases[] = {text->substr(0, text->size() / 2), "{\"format\": \"kinojgm-flight\", \"version\": 1}",
                               "not json at all", ""};
  for (const std::string& bad : cases) {
    spit(in, bad);
    fs::remove(out);
    std::string err;
    const int rc = runView("'" + in + "' -o '" + out + "'", &err);
    EXPECT_NE(rc, 0) << "accepted: " << bad.substr(0, 60);
    EXPECT_FALSE(fs::exists(out)) << "wrote an output file for: " << bad.substr(0, 60);
    EXPECT_NE(err.find("kinojgm-view: ParseError"), std::string::npos) << err;
    EXPECT_NE(err.find(in), std::string::npos) << "the message should name the input: " << err;
    // No temporary file left next to the output either.
    for (const auto& e : fs::directory_iterator(fs::path(out).parent_path()))
      EXPECT_EQ(e.path().string().rfind(out + ".tmp", 0), std::string::npos) << e.path();
  }
  fs::remove(in);
}

TEST(KinojgmView, ValidFlightWritesThePage) {
  if (!flightViewerAvailable()) GTEST_SKIP() << "built without the viewer";
  const std::string in = tempPath("good.json");
  const std::string out = tempPath("good.html");
  ASSERT_TRUE(writeFlightJson(sampleRecord(), in));
  std::string err;
  EXPECT_EQ(runView("'" + in + "' -o '" + out + "'", &err), 0) << err;
  EXPECT_TRUE(fs::exists(out));
  EXPECT_GT(fs::file_size(out), 100000u);  // three.js is inside
  fs::remove(in);
  fs::remove(out);
}

TEST(KinojgmView, UnknownFlagIsNamedAndMissingOutputIsAnError) {
  const std::string in = tempPath("flags.json");
  ASSERT_TRUE(writeFlightJson(sampleRecord(), in));
  std::string err;
  EXPECT_NE(runView("--bogus-flag '" + in + "' -o y.html", &err), 0);
  EXPECT_NE(err.find("--bogus-flag"), std::string::npos) << err;
  EXPECT_NE(runView("'" + in + "'", &err), 0);
  EXPECT_NE(err.find("--output"), std::string::npos) << err;
  EXPECT_NE(runView("/nonexistent/FLIGHT.json -o y.html", &err), 0);
  EXPECT_NE(err.find("/nonexistent/FLIGHT.json"), std::string::npos) << err;
  EXPECT_EQ(runView("--help", &err), 0);
  EXPECT_EQ(runView("--version", &err), 0);
  fs::remove(in);
}
#endif

}  // namespace
}  // namespace kinojgm
