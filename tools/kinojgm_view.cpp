// kinojgm-view FLIGHT.json -o flight.html: the flight viewer page of a FLIGHT.json
// (the format of kinojgm/io/flight_json.hpp). Exit status 0 on success, 1 when the
// input cannot be read or is malformed (no output file is written then), 2 for bad
// arguments (CLI11's codes otherwise).
#include <CLI/CLI.hpp>
#include <cstddef>
#include <iostream>
#include <string>

#include "kinojgm/io/flight_html.hpp"
#include "kinojgm/io/flight_json.hpp"

int main(int argc, char** argv) {
  CLI::App app{"kinojgm-view: writes one self-contained HTML page (three.js and the data inside; it opens "
               "offline) replaying a flight recorded as FLIGHT.json",
               "kinojgm-view"};
  std::string input;
  std::string output;
  kinojgm::ViewerOptions options;
  app.add_option("flight", input, "FLIGHT.json to read")->required()->check(CLI::ExistingFile);
  app.add_option("-o,--output", output, "HTML file to write (written only if the input is valid)")->required();
  app.add_option("--title", options.title, "page title (default: the flight's name)");
  app.add_option("--max-samples", options.max_samples, "samples shown (evenly thinned)")
      ->capture_default_str()->check(CLI::Range(std::size_t{2}, std::size_t{1} << 30));
  app.add_option("--max-map-snapshots", options.max_map_snapshots, "map snapshots shown (evenly thinned)")
      ->capture_default_str()->check(CLI::Range(std::size_t{1}, std::size_t{1} << 30));
  app.add_option("--max-map-bytes", options.max_map_bytes, "budget of the encoded map snapshots [bytes]")
      ->capture_default_str();
  app.set_version_flag("--version", std::string("kinojgm-view 0.1.0 (FLIGHT.json version ") +
                                        std::to_string(kinojgm::kFlightJsonVersion) + ")");
  CLI11_PARSE(app, argc, argv);

  if (!kinojgm::flightViewerAvailable()) {
    std::cerr << "kinojgm-view: this kinojgm was built without the flight viewer (KINOJGM_VIEWER=OFF)\n";
    return 1;
  }
  kinojgm::FlightRecord record;
  if (kinojgm::Check c = kinojgm::readFlightJson(input, &record); !c) {
    std::cerr << "kinojgm-view: " << c << "\n";
    return 1;
  }
  // writeFlightHtml writes a temporary file and renames it: no partial output.
  if (kinojgm::Check c = kinojgm::writeFlightHtml(record, output, options); !c) {
    std::cerr << "kinojgm-view: " << c << "\n";
    return 1;
  }
  std::cout << "kinojgm-view: wrote " << output << " (" << record.samples.size() << " samples, "
            << record.replans.size() << " replans, " << record.maps.size() << " map snapshots)\n";
  return 0;
}
