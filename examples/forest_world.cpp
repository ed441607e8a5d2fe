// forest_world: builds a random forest (the paper's Table I maps), prints its
// statistics and writes an SVG top view.
//
//   forest_world [--obstacles N] [--seed S] [--out FILE.svg]   (--help for all options)
//
// Command line: examples/kinojgm_cli.hpp (exit 2 on a bad flag or value).
#include <cstdio>
#include <string>

#include "kinojgm/io.hpp"
#include "kinojgm/world.hpp"
#include "kinojgm_cli.hpp"

int main(int argc, char** argv) {
  kinojgm::ForestParams params;
  std::string out = "forest.svg";
  CLI::App app{"Builds a random forest of vertical cylinders (the paper's Table I maps), prints its statistics "
               "and writes an SVG top view.",
               "forest_world"};
  kinojgm::cli::addVersion(app);
  app.add_option("--obstacles", params.num_obstacles, "number of trunks (Table I: 499, 249, 149)")
      ->check(CLI::Range(0, 100000))
      ->capture_default_str();
  kinojgm::cli::addSeedOption(app, "--seed", &params.seed, "forest seed (same seed, same forest on every machine)");
  kinojgm::cli::addVec3Option(app, "--size", &params.size, "extent x,y,z [m] (x, y centred on 0, z from 0)");
  app.add_option("--radius-min", params.radius_min, "smallest trunk radius [m]")->capture_default_str();
  app.add_option("--radius-max", params.radius_max, "largest trunk radius [m]")->capture_default_str();
  app.add_option("--out", out, "SVG top view to write")->capture_default_str();
  if (const int code = kinojgm::cli::parse(app, argc, argv); code >= 0) return code;
  if (const kinojgm::Check valid = params.validate(); !valid) {
    std::fprintf(stderr, "forest_world: %s\n", valid.message().c_str());
    return kinojgm::cli::kUsageError;
  }
  const auto world = kinojgm::makeRandomForest(params);
  if (!world) {
    std::fprintf(stderr, "forest_world: %s\n", world.message().c_str());
    return 1;
  }
  const kinojgm::WorldStats stats = kinojgm::computeStats(*world);
  const kinojgm::Aabb& b = world->bounds();
  std::printf("forest: %.0f x %.0f x %.0f m, seed %llu\n", b.size().x(), b.size().y(), b.size().z(),
              static_cast<unsigned long long>(params.seed));
  std::printf("  cylinders        %zu (radius %.2f .. %.2f m)\n", stats.cylinders, stats.radius_min, stats.radius_max);
  std::printf("  boxes            %zu (floor included)\n", stats.boxes);
  std::printf("  footprint        %.1f %% of the area\n", 100.0 * stats.footprint_fraction);
  kinojgm::SvgWriter svg(b.min.head<2>(), b.max.head<2>(), 20.0);
  kinojgm::drawWorldTopView(svg, *world);
  if (const auto saved = svg.save(out); !saved) {
    std::fprintf(stderr, "forest_world: %s\n", saved.message().c_str());
    return 1;
  }
  std::printf("  top view         %s\n", out.c_str());
  return 0;
}
