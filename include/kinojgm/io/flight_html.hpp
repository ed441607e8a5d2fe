#pragma once
/// @file
/// The flight viewer: one self-contained HTML file per flight (three.js, the viewer's
/// script and the flight's data inlined; it opens offline in any WebGL browser).
///
/// The page shows the ground-truth obstacles, floor, start and goal; the known map at
/// the cursor time (occupied voxels as instanced cubes, optionally coloured by height);
/// the flown path coloured by speed or tracking error; the vehicle as a body frame with
/// its attitude; the global, whole, committed and safe routes and the corridor
/// polytopes of the replan at or before the cursor; a time slider with play / pause and
/// speed; orbit / pan / zoom and a chase camera; and plots of speed, tracking error,
/// e_f (true and estimated) and per-stage compute time with a cursor on the slider's
/// time. Once built, the page sets `window.kinojgmViewer` (counts, setTime(t),
/// vehicle position) and `data-kv-ready="1"` on <body>, for tests.
///
/// The writer thins the record for display only (samples, replans, route points and
/// map snapshots, within ViewerOptions' budgets); the record itself is not changed.

#include <cstddef>
#include <string>

#include "kinojgm/core/result.hpp"
#include "kinojgm/io/flight_record.hpp"

namespace kinojgm {

/// Display budgets of writeFlightHtml(). The defaults keep a 60 s flight (20 Hz
/// samples, 4 Hz replans, one map snapshot per replan) under 10 MB.
struct ViewerOptions {
  std::string title;                        ///< Page title; empty uses FlightRecord::name.
  std::size_t max_samples{3000};            ///< Samples shown, evenly thinned (first and last kept); >= 2.
  std::size_t max_replans{600};             ///< Replans shown, evenly thinned; >= 1.
  std::size_t max_route_points{300};        ///< Points per route polyline, evenly thinned; >= 2.
  std::size_t max_map_snapshots{240};       ///< Map snapshots shown, evenly thinned; >= 1.
  /// Budget of the encoded map snapshots [bytes]. Snapshots are stored as the voxels
  /// added and removed since the previous one; while the encoding exceeds the budget,
  /// every other snapshot is dropped (down to one, which is kept whatever its size).
  std::size_t max_map_bytes{6000000};
  int decimals{3};                          ///< Decimals of the coordinates written (3: mm); 1..9.

  /// kInvalidArgument naming the field outside its range.
  Check validate() const;
};

/// True when this build has the viewer (configured with KINOJGM_VIEWER=ON, which needs
/// node and npm to inline three.js). Without it flightHtml() and writeFlightHtml()
/// return kIoError saying so.
bool flightViewerAvailable();

/// The HTML document of `record`. kInvalidArgument for an invalid record or options;
/// kIoError when the viewer is not built in.
Result<std::string> flightHtml(const FlightRecord& record, const ViewerOptions& options = ViewerOptions{});

/// Writes flightHtml() to `path`; the file appears complete or not at all (a
/// temporary file next to it, renamed). Errors as flightHtml(), and kIoError naming
/// the path when it cannot be written.
Check writeFlightHtml(const FlightRecord& record, const std::string& path,
                      const ViewerOptions& options = ViewerOptions{});

}  // namespace kinojgm
