// The shared command-line helpers (examples/kinojgm_cli.hpp): the x,y,z, seed and
// seed-range parsers and the convention's exit statuses and messages.
#include <gtest/gtest.h>

#include <sstream>
#include <string>
#include <vector>

#include "kinojgm_cli.hpp"

namespace kinojgm {
namespace {

TEST(Cli, Vec3ParsesThreeFiniteNumbersAndNothingElse) {
  Vec3 v = Vec3::Zero();
  ASSERT_TRUE(cli::parseVec3("-1,2.5,0", &v));
  EXPECT_EQ(v, Vec3(-1.0, 2.5, 0.0));
  for (const char* bad : {"", "1,2", "1,2,3,4", "1,,3", "1,2,x", "nan,0,0", "1,2,inf", "1;2;3"}) {
    Vec3 w(7, 7, 7);
    EXPECT_FALSE(cli::parseVec3(bad, &w)) << bad;
    EXPECT_EQ(w, Vec3(7, 7, 7)) << bad;  // untouched
  }
}

TEST(Cli, SeedsAreUnsignedDecimalsWithoutWrapAround) {
  std::uint64_t s = 0;
  ASSERT_TRUE(cli::parseSeed("18446744073709551615", &s));
  EXPECT_EQ(s, 18446744073709551615ull);
  for (const char* bad : {"", "-1", "+1", "1e3", "0x10", "18446744073709551616", " 1"}) EXPECT_FALSE(cli::parseSeed(bad, &s)) << bad;
}

TEST(Cli, SeedRangesAreInclusiveAndOrdered) {
  cli::SeedRange r;
  ASSERT_TRUE(cli::parseSeedRange("3..7", &r));
  EXPECT_EQ(r.first, 3u);
  EXPECT_EQ(r.last, 7u);
  EXPECT_EQ(r.count(), 5u);
  ASSERT_TRUE(cli::parseSeedRange("9", &r));
  EXPECT_EQ(r.count(), 1u);
  for (const char* bad : {"", "7..3", "1..", "..4", "a..b", "-1..2", "1...3"}) EXPECT_FALSE(cli::parseSeedRange(bad, &r)) << bad;
}

struct Parsed {
  int code;
  std::string out, err;
};

Parsed run(const std::vector<std::string>& args, Vec3* wind, std::uint64_t* seed, cli::SeedRange* seeds) {
  CLI::App app{"test program", "prog"};
  cli::addVersion(app);
  cli::addVec3Option(app, "--wind", wind, "wind [m/s^2]");
  cli::addSeedOption(app, "--seed", seed, "seed");
  cli::addSeedRangeOption(app, "--seeds", seeds, "seeds");
  std::ostringstream out, err;
  const int code = cli::parse(app, args, out, err);
  return {code, out.str(), err.str()};
}

TEST(Cli, ParseFollowsTheConvention) {
  Vec3 wind(0, 2, 0);
  std::uint64_t seed = 1;
  cli::SeedRange seeds{1, 10};
  Parsed p = run({"--help"}, &wind, &seed, &seeds);
  EXPECT_EQ(p.code, 0);
  EXPECT_NE(p.out.find("--wind X,Y,Z=0,2,0"), std::string::npos) << p.out;  // default shown
  EXPECT_NE(p.out.find("--seeds A..B=1..10"), std::string::npos) << p.out;
  p = run({"--version"}, &wind, &seed, &seeds);
  EXPECT_EQ(p.code, 0);
  EXPECT_EQ(p.out, std::string("prog ") + KINOJGM_VERSION + "\n");
  p = run({"--wind", "1,2"}, &wind, &seed, &seeds);
  EXPECT_EQ(p.code, cli::kUsageError);
  EXPECT_NE(p.err.find("--wind: '1,2' is not three numbers"), std::string::npos) << p.err;
  p = run({"--speed", "3"}, &wind, &seed, &seeds);
  EXPECT_EQ(p.code, cli::kUsageError);
  EXPECT_NE(p.err.find("--speed"), std::string::npos) << p.err;
  p = run({"--wind=-1,2,0", "--seed", "42", "--seeds", "4..6"}, &wind, &seed, &seeds);
  EXPECT_EQ(p.code, -1) << p.err;
  EXPECT_EQ(wind, Vec3(-1, 2, 0));
  EXPECT_EQ(seed, 42u);
  EXPECT_EQ(seeds.first, 4u);
  EXPECT_EQ(seeds.last, 6u);
}

}  // namespace
}  // namespace kinojgm
