#pragma once
// Shared command-line helpers of kinojgm's executables (examples/, benchmarks/),
// on CLI11 (Debian's libcli11-dev, header-only). Targets get it by linking
// kinojgm_cli (top-level CMakeLists.txt), which also defines KINOJGM_VERSION.
//
// THE CONVENTION (every kinojgm executable follows it):
//   - GNU long options, `--name value` or `--name=value`; words joined by '-'.
//   - The same name for the same thing everywhere:
//       --seed S         seed of everything random (an unsigned integer)
//       --seeds A..B     a range of seeds, inclusive ("7" is 7..7)
//       --obstacles N    trunks of the random forest (Table I/II: 499, 249, 149)
//       --wind X,Y,Z     nominal wind as an acceleration [m/s^2], world frame (ENU)
//       --config FILE    a configuration file
//       --out FILE       the one output file (SVG, model, CSV)
//       --out-dir DIR    the directory for several output files
//       --json FILE      a machine-readable report (JSON) besides the text one
//     Units are SI and written into the help text ("[m/s^2]"); a unit other than
//     SI is spelled in the flag's name (--budget-ms).
//   - Every option's help shows its default; --help (-h) prints it and exits 0;
//     --version prints "<program> <kinojgm version>" and exits 0.
//   - A bad flag or value exits 2 with a one-line message on stderr that names the
//     flag and the value, then "Run with --help for more information.".
//     1 is a run-time failure; other non-zero codes are documented per program.
//   - Reports go to stdout, progress and errors to stderr.
//
// Typical use:
//
//   CLI::App app{"what the program does", "forest_world"};
//   kinojgm::cli::addVersion(app);
//   kinojgm::cli::addSeedOption(app, "--seed", &seed, "forest seed");
//   kinojgm::cli::addVec3Option(app, "--wind", &wind, "nominal wind [m/s^2]");
//   if (const int code = kinojgm::cli::parse(app, argc, argv); code >= 0) return code;

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "kinojgm/core/types.hpp"

#ifndef KINOJGM_VERSION
#define KINOJGM_VERSION "unknown"
#endif

namespace kinojgm {
namespace cli {

/// Exit status of a usage error (bad flag or value).
inline constexpr int kUsageError = 2;

/// kinojgm's version (the CMake project version).
inline const char* version() { return KINOJGM_VERSION; }

/// Adds --version, printing "<app name> <kinojgm version>".
inline void addVersion(CLI::App& app) { app.set_version_flag("--version", app.get_name() + " " + version()); }

/// Parses "x,y,z" (three finite numbers, no spaces needed) into v. False otherwise.
inline bool parseVec3(const std::string& s, Vec3* v) {
  std::vector<double> xs;
  std::size_t pos = 0;
  while (pos <= s.size()) {
    const std::size_t comma = std::min(s.find(',', pos), s.size());
    const std::string item = s.substr(pos, comma - pos);
    char* end = nullptr;
    const double x = std::strtod(item.c_str(), &end);
    if (item.empty() || end != item.c_str() + item.size() || !std::isfinite(x)) return false;
    xs.push_back(x);
    pos = comma + 1;
  }
  if (xs.size() != 3) return false;
  *v = Vec3(xs[0], xs[1], xs[2]);
  return true;
}

/// "x,y,z" of a vector, as --help shows a default.
inline std::string formatVec3(const Vec3& v) {
  std::ostringstream s;
  s << v.x() << "," << v.y() << "," << v.z();
  return s.str();
}

/// Parses a seed: decimal digits only (no sign), at most 2^64 - 1. False otherwise.
inline bool parseSeed(const std::string& s, std::uint64_t* out) {
  if (s.empty() || s.size() > 20 || s.find_first_not_of("0123456789") != std::string::npos) return false;
  errno = 0;
  const unsigned long long v = std::strtoull(s.c_str(), nullptr, 10);
  if (errno == ERANGE) return false;
  *out = static_cast<std::uint64_t>(v);
  return true;
}

/// An inclusive range of seeds, "A..B" or "A".
struct SeedRange {
  std::uint64_t first{1};
  std::uint64_t last{1};
  std::uint64_t count() const { return last - first + 1; }
};

/// Parses "A..B" (A <= B) or "A" into r. False otherwise.
inline bool parseSeedRange(const std::string& s, SeedRange* r) {
  const std::size_t dots = s.find("..");
  SeedRange out;
  if (dots == std::string::npos) {
    if (!parseSeed(s, &out.first)) return false;
    out.last = out.first;
  } else if (!parseSeed(s.substr(0, dots), &out.first) || !parseSeed(s.substr(dots + 2), &out.last) ||
             out.last < out.first) {
    return false;
  }
  *r = out;
  return true;
}

/// Adds an "x,y,z" option that fills *v; its current value is the default shown.
inline CLI::Option* addVec3Option(CLI::App& app, const std::string& name, Vec3* v, const std::string& help) {
  CLI::Option* o = app.add_option_function<std::string>(
      name,
      [v, name](const std::string& s) {
        if (!parseVec3(s, v)) throw CLI::ValidationError(name, "'" + s + "' is not three numbers x,y,z");
      },
      help);
  o->type_name("X,Y,Z")->default_str(formatVec3(*v));
  return o;
}

/// Adds a seed option (an unsigned decimal; "-1" is refused, not wrapped around)
/// that fills *seed; its current value is the default shown.
inline CLI::Option* addSeedOption(CLI::App& app, const std::string& name, std::uint64_t* seed, const std::string& help) {
  CLI::Option* o = app.add_option_function<std::string>(
      name,
      [seed, name](const std::string& s) {
        if (!parseSeed(s, seed)) throw CLI::ValidationError(name, "'" + s + "' is not a seed (0 .. 2^64-1)");
      },
      help);
  o->type_name("UINT")->default_str(std::to_string(*seed));
  return o;
}

/// Adds an "A..B" seed-range option that fills *r.
inline CLI::Option* addSeedRangeOption(CLI::App& app, const std::string& name, SeedRange* r, const std::string& help) {
  CLI::Option* o = app.add_option_function<std::string>(
      name,
      [r, name](const std::string& s) {
        if (!parseSeedRange(s, r)) throw CLI::ValidationError(name, "'" + s + "' is not a seed range A..B (A <= B)");
      },
      help);
  std::string def = std::to_string(r->first);
  if (r->last != r->first) def += ".." + std::to_string(r->last);
  o->type_name("A..B")->default_str(def);
  return o;
}

/// Parses argv into app. Returns -1 when the program should go on; otherwise the
/// exit status: 0 after --help or --version (printed to `out`), kUsageError after
/// a bad flag or value (one line naming it, to `err`).
inline int parse(CLI::App& app, int argc, const char* const* argv, std::ostream& out = std::cout,
                 std::ostream& err = std::cerr) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    out << app.help();
    return 0;
  } catch (const CLI::CallForAllHelp&) {
    out << app.help("", CLI::AppFormatMode::All);
    return 0;
  } catch (const CLI::CallForVersion&) {
    out << app.version() << "\n";
    return 0;
  } catch (const CLI::ParseError& e) {
    err << app.get_name() << ": " << e.what() << "\nRun with --help for more information.\n";
    return kUsageError;
  }
  return -1;
}

/// parse() for an argument list without the program name (tools run in-process).
inline int parse(CLI::App& app, std::vector<std::string> args, std::ostream& out, std::ostream& err) {
  try {
    std::reverse(args.begin(), args.end());  // CLI11 takes them last first.
    app.parse(args);
  } catch (const CLI::CallForHelp&) {
    out << app.help();
    return 0;
  } catch (const CLI::CallForAllHelp&) {
    out << app.help("", CLI::AppFormatMode::All);
    return 0;
  } catch (const CLI::CallForVersion&) {
    out << app.version() << "\n";
    return 0;
  } catch (const CLI::ParseError& e) {
    err << app.get_name() << ": " << e.what() << "\nRun with --help for more information.\n";
    return kUsageError;
  }
  return -1;
}

}  // namespace cli
}  // namespace kinojgm
