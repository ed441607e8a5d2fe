#pragma once
/// @file
/// Static SVG pictures of one closed-loop flight (issue 15): the top view of a
/// FlightRecord (forest, the known map at the end, the committed routes and corridors
/// of the replans, the flown path coloured by tracking error) and time series in the
/// manner of the paper's Fig. 8 (disturbance true and estimated, position error,
/// speed). Pure SVG text, no dependencies; for the interactive 3-D replay see
/// kinojgm/io/flight_html.hpp.
///
/// Bad input never aborts: an empty record or log gives kInvalidArgument with a
/// message; non-finite samples, points and polytopes are skipped (no "nan" or "inf"
/// ever reaches the SVG text).

#include <limits>
#include <string>
#include <vector>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"
#include "kinojgm/corridor/polytope.hpp"
#include "kinojgm/io/flight_record.hpp"
#include "kinojgm/sim/flight_runner.hpp"

namespace kinojgm {

/// What flightTopViewSvg() draws, and the budgets that keep the file small.
struct FlightTopViewOptions {
  double pixels_per_metre{20.0};  ///< Picture scale [px/m], > 0.
  bool draw_known_map{true};      ///< The last map snapshot's occupied voxels, projected on x-y.
  /// Voxels whose centre is at most this far above FlightRecord::floor_z are the
  /// ground and are not drawn [m].
  double map_floor_margin{0.25};
  int max_map_voxels{30000};      ///< Projected map cells drawn at most (evenly thinned), >= 0.
  bool draw_routes{true};         ///< The committed routes of the replans (thin, translucent).
  int max_routes{150};            ///< Committed routes drawn at most (evenly chosen replans), >= 0.
  int max_route_points{100};      ///< Points per route at most (evenly thinned), >= 2.
  bool draw_corridors{true};      ///< The corridors, sliced at slice_z (translucent polygons).
  int corridor_every{1};          ///< Draw the corridor of every k-th replan only, >= 1.
  int max_corridors{40};          ///< Replans whose corridor is drawn at most (evenly chosen), >= 0.
  /// Altitude of the corridor slices [m]; NaN (default): per replan, the mean z of its
  /// committed route (or of the whole route, or the start's z when both are empty).
  double slice_z{std::numeric_limits<double>::quiet_NaN()};
  int max_path_segments{3000};    ///< Coloured segments of the flown path at most, >= 1.
  /// Upper end of the colour scale [m]; <= 0 (default): the largest tracking error.
  /// The lower end is the smallest tracking error.
  double error_scale_max{0.0};
  std::string title;              ///< Title line; empty: FlightRecord::name.

  /// kInvalidArgument naming the first offending field.
  Check validate() const;
};

/// The 2-D slice of a polytope at altitude z: the convex polygon
/// {(x, y) : A (x, y, z)' <= b}, counter-clockwise, computed by clipping the square
/// |x|, |y| <= half_extent [m] with each face's half-plane (Sutherland-Hodgman).
/// O(faces^2). Empty when the slice is empty or degenerate (area below 1e-12 m^2),
/// when any entry of A, b or z is non-finite, or when A and b sizes differ.
std::vector<Vec2> polytopeSliceXY(const Polytope& poly, double z, double half_extent = 1e4);

/// The colour of the tracking-error scale at u in [0, 1] (clamped; NaN gives the
/// colour of 0) as "#rrggbb": u = 0 is the smallest error (blue), u = 1 the largest
/// (red). The legend's gradient ends are exactly colourScale(0) and colourScale(1).
std::string errorColourScale(double u);

/// The top view of `record`, in metres (x right, y up) over its bounds' x-y:
/// forest discs and boxes (ground truth), the known map at the end (light squares),
/// committed routes, corridor slices, the flown path as segments coloured by the
/// tracking error |p - p_ref| (segment i -> i+1 gets the colour of sample i's error)
/// with a legend giving the scale's ends in metres, start (blue) and goal (green),
/// and a scale bar. Samples with a non-finite p or p_ref are skipped.
/// kInvalidArgument for invalid options, invalid bounds, or a record without any
/// finite sample.
Result<std::string> flightTopViewSvg(const FlightRecord& record, const FlightTopViewOptions& options = {});
/// flightTopViewSvg() written to `path` (atomically); its error or kIoError.
Check writeFlightTopViewSvg(const FlightRecord& record, const std::string& path,
                            const FlightTopViewOptions& options = {});

/// Layout of flightTimeSeriesSvg().
struct FlightTimeSeriesOptions {
  double width_px{900.0};         ///< Picture width [px], >= 300.
  double panel_height_px{190.0};  ///< Height of each of the three panels [px], >= 60.
  int max_points{2000};           ///< Points per curve at most (evenly thinned), >= 2.
  std::string title{"Flight"};    ///< Title line.

  /// kInvalidArgument naming the first offending field.
  Check validate() const;
};

/// Time series in the manner of the paper's Fig. 8, three stacked panels sharing the
/// time axis t [s]:
///  (a) `<g id="panel-disturbance">`: the disturbance n_f per component, true (solid)
///      and estimated (dashed), one colour per axis (x red, y green, z blue) [m/s^2]:
///      six polylines;
///  (b) `<g id="panel-error">`: the position error |p - p_ref| [m]: one polyline;
///  (c) `<g id="panel-speed">`: the speed |v| [m/s]: one polyline.
/// Every panel has ticks with numeric labels, an axis title with units and a legend;
/// axes, ticks and legend swatches are `<line>`s, so the document holds exactly eight
/// `<polyline>`s. Takes FlightLogSample (e_f in m/s^2). A sample with a non-finite
/// t is dropped; a non-finite value leaves that point out of its curve only.
/// kInvalidArgument for invalid options or a log without any finite t.
Result<std::string> flightTimeSeriesSvg(const std::vector<FlightLogSample>& log,
                                        const FlightTimeSeriesOptions& options = {});
/// The same from a FlightResult's log.
Result<std::string> flightTimeSeriesSvg(const FlightResult& result, const FlightTimeSeriesOptions& options = {});
/// The same from a FlightRecord's samples, whose e_f are forces [N]: divided by
/// `mass` [kg] (> 0, otherwise kInvalidArgument) to give m/s^2.
Result<std::string> flightTimeSeriesSvg(const FlightRecord& record, double mass,
                                        const FlightTimeSeriesOptions& options = {});
/// flightTimeSeriesSvg(log) written to `path` (atomically); its error or kIoError.
Check writeFlightTimeSeriesSvg(const std::vector<FlightLogSample>& log, const std::string& path,
                               const FlightTimeSeriesOptions& options = {});

}  // namespace kinojgm
