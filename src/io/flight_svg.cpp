#include "kinojgm/io/flight_svg.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>
#include <utility>

#include "atomic_file.hpp"
#include "kinojgm/io/svg.hpp"

namespace kinojgm {

namespace {

/// Fixed-point number text; a non-finite value (never expected here) becomes "0" so
/// that no "nan" or "inf" reaches the document.
std::string num(double v, int digits = 2) {
  if (!std::isfinite(v)) return "0";
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

/// `count` indices spread evenly over [0, n), first and last included (all when n <= count).
std::vector<std::size_t> evenIndices(std::size_t n, std::size_t count) {
  std::vector<std::size_t> idx;
  if (n == 0 || count == 0) return idx;
  if (n <= count) {
    for (std::size_t i = 0; i < n; ++i) idx.push_back(i);
    return idx;
  }
  if (count == 1) return {0};
  for (std::size_t k = 0; k < count; ++k) {
    const std::size_t i = (k * (n - 1) + (count - 1) / 2) / (count - 1);
    if (idx.empty() || idx.back() != i) idx.push_back(i);
  }
  return idx;
}

/// A "nice" tick step (1, 2 or 5 times a power of ten) giving about `target` ticks.
double niceStep(double range, int target) {
  if (!(range > 0.0) || !std::isfinite(range)) return 1.0;
  const double raw = range / std::max(1, target);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / mag;
  return (f < 1.5 ? 1.0 : f < 3.5 ? 2.0 : f < 7.5 ? 5.0 : 10.0) * mag;
}

/// Decimal digits to print ticks of this step.
int stepDigits(double step) { return std::clamp(static_cast<int>(std::ceil(-std::log10(step) - 1e-9)), 0, 6); }

Vec3 rgbOf(const char* hex) {
  unsigned r = 0, g = 0, b = 0;
  std::sscanf(hex + 1, "%2x%2x%2x", &r, &g, &b);
  return Vec3(r, g, b);
}

double pathError(const FlightSample& s) { return (s.p - s.p_ref).norm(); }

}  // namespace

Check FlightTopViewOptions::validate() const {
  if (!(pixels_per_metre > 0.0) || !std::isfinite(pixels_per_metre))
    return Error(Status::kInvalidArgument, "FlightTopViewOptions: pixels_per_metre must be finite and > 0");
  if (!std::isfinite(map_floor_margin))
    return Error(Status::kInvalidArgument, "FlightTopViewOptions: map_floor_margin must be finite");
  if (max_map_voxels < 0) return Error(Status::kInvalidArgument, "FlightTopViewOptions: max_map_voxels must be >= 0");
  if (max_routes < 0) return Error(Status::kInvalidArgument, "FlightTopViewOptions: max_routes must be >= 0");
  if (max_route_points < 2)
    return Error(Status::kInvalidArgument, "FlightTopViewOptions: max_route_points must be >= 2");
  if (corridor_every < 1) return Error(Status::kInvalidArgument, "FlightTopViewOptions: corridor_every must be >= 1");
  if (max_corridors < 0) return Error(Status::kInvalidArgument, "FlightTopViewOptions: max_corridors must be >= 0");
  if (std::isinf(slice_z)) return Error(Status::kInvalidArgument, "FlightTopViewOptions: slice_z must be finite or NaN");
  if (max_path_segments < 1)
    return Error(Status::kInvalidArgument, "FlightTopViewOptions: max_path_segments must be >= 1");
  if (!std::isfinite(error_scale_max))
    return Error(Status::kInvalidArgument, "FlightTopViewOptions: error_scale_max must be finite");
  return ok();
}

Check FlightTimeSeriesOptions::validate() const {
  if (!(width_px >= 300.0) || !std::isfinite(width_px))
    return Error(Status::kInvalidArgument, "FlightTimeSeriesOptions: width_px must be finite and >= 300");
  if (!(panel_height_px >= 60.0) || !std::isfinite(panel_height_px))
    return Error(Status::kInvalidArgument, "FlightTimeSeriesOptions: panel_height_px must be finite and >= 60");
  if (max_points < 2) return Error(Status::kInvalidArgument, "FlightTimeSeriesOptions: max_points must be >= 2");
  return ok();
}

std::vector<Vec2> polytopeSliceXY(const Polytope& poly, double z, double half_extent) {
  std::vector<Vec2> poly_xy;
  if (poly.A.rows() != poly.b.size() || !std::isfinite(z) || !(half_extent > 0.0) || !std::isfinite(half_extent) ||
      !poly.A.allFinite() || !poly.b.allFinite())
    return poly_xy;
  const double R = half_extent;
  poly_xy = {Vec2(-R, -R), Vec2(R, -R), Vec2(R, R), Vec2(-R, R)};
  std::vector<Vec2> next;
  for (Eigen::Index i = 0; i < poly.A.rows() && !poly_xy.empty(); ++i) {
    // Face i at altitude z: a_x x + a_y y <= b_i - a_z z.
    const Vec2 a(poly.A(i, 0), poly.A(i, 1));
    const double c = poly.b[i] - poly.A(i, 2) * z;
    if (a.squaredNorm() < 1e-24) {
      if (c < 0.0) poly_xy.clear();  // a horizontal face below or above z: nothing is left
      continue;
    }
    next.clear();
    for (std::size_t k = 0; k < poly_xy.size(); ++k) {
      const Vec2& p = poly_xy[k];
      const Vec2& q = poly_xy[(k + 1) % poly_xy.size()];
      const double dp = a.dot(p) - c, dq = a.dot(q) - c;
      if (dp <= 0.0) next.push_back(p);
      if ((dp < 0.0 && dq > 0.0) || (dp > 0.0 && dq < 0.0)) next.push_back(p + (dp / (dp - dq)) * (q - p));
    }
    poly_xy.swap(next);
  }
  double area2 = 0.0;
  for (std::size_t k = 0; k < poly_xy.size(); ++k) {
    const Vec2& p = poly_xy[k];
    const Vec2& q = poly_xy[(k + 1) % poly_xy.size()];
    area2 += p.x() * q.y() - p.y() * q.x();
  }
  if (poly_xy.size() < 3 || !(0.5 * area2 > 1e-12)) poly_xy.clear();
  return poly_xy;
}

std::string errorColourScale(double u) {
  static const char* const kStops[] = {"#2166ac", "#1a9850", "#f1a340", "#d7191c"};
  constexpr int kN = 4;
  if (!std::isfinite(u)) u = 0.0;
  u = std::clamp(u, 0.0, 1.0);
  const double s = u * (kN - 1);
  const int i = std::min(static_cast<int>(std::floor(s)), kN - 2);
  const double f = s - i;
  const Vec3 c = (1.0 - f) * rgbOf(kStops[i]) + f * rgbOf(kStops[i + 1]);
  char buf[8];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", static_cast<unsigned>(std::lround(c.x())),
                static_cast<unsigned>(std::lround(c.y())), static_cast<unsigned>(std::lround(c.z())));
  return buf;
}

Result<std::string> flightTopViewSvg(const FlightRecord& record, const FlightTopViewOptions& options) {
  if (Check c = options.validate(); !c) return Error(c.status(), c.message());
  const Aabb& bounds = record.bounds;
  if (!bounds.min.allFinite() || !bounds.max.allFinite() || !(bounds.max.x() > bounds.min.x()) ||
      !(bounds.max.y() > bounds.min.y()))
    return Error(Status::kInvalidArgument, "flightTopViewSvg: the record's bounds are not a finite box");
  std::vector<std::size_t> good;  // samples with finite p and p_ref
  for (std::size_t i = 0; i < record.samples.size(); ++i)
    if (record.samples[i].p.allFinite() && record.samples[i].p_ref.allFinite()) good.push_back(i);
  if (good.empty())
    return Error(Status::kInvalidArgument, record.samples.empty() ? "flightTopViewSvg: the record has no samples"
                                                                  : "flightTopViewSvg: the record has no finite sample");

  const Vec2 lo = bounds.min.head<2>(), hi = bounds.max.head<2>();
  SvgWriter svg(lo, hi, options.pixels_per_metre);
  const double ppm = svg.scale();

  // Ground truth.
  svg.rect(lo, hi, "#f8f8f8", "#404040", 0.05);
  for (const Box& box : record.boxes) {
    if (!box.min.allFinite() || !box.max.allFinite() || box.max.z() <= bounds.min.z()) continue;  // the floor
    svg.rect(box.min.head<2>(), box.max.head<2>(), "#8a8a8a");
  }
  for (const Cylinder& c : record.cylinders)
    if (c.center_xy.allFinite() && std::isfinite(c.radius) && c.radius > 0.0)
      svg.circle(c.center_xy, c.radius, "#3d6b35");

  // The known map at the end: the last snapshot's voxels above the floor, projected
  // on the x-y grid (a column of voxels is one square), one path for all of them.
  if (options.draw_known_map && !record.maps.empty() && record.map_resolution > 0.0 &&
      std::isfinite(record.map_resolution)) {
    const double res = record.map_resolution;
    std::set<std::pair<long long, long long>> cells;
    for (const Vec3& c : record.maps.back().occupied) {
      if (!c.allFinite() || c.z() <= record.floor_z + options.map_floor_margin) continue;
      if (c.x() < lo.x() || c.x() > hi.x() || c.y() < lo.y() || c.y() > hi.y()) continue;
      cells.emplace(static_cast<long long>(std::floor(c.x() / res)), static_cast<long long>(std::floor(c.y() / res)));
    }
    const std::vector<std::pair<long long, long long>> all(cells.begin(), cells.end());
    std::string d;
    const std::string w = num(res * ppm);
    for (const std::size_t k : evenIndices(all.size(), static_cast<std::size_t>(options.max_map_voxels))) {
      const Vec2 p = svg.toPixels(Vec2(all[k].first * res, (all[k].second + 1) * res));
      d += "M" + num(p.x(), 1) + " " + num(p.y(), 1) + "h" + w + "v" + w + "h-" + w + "z";
    }
    if (!d.empty()) svg.raw("<path id=\"known-map\" fill=\"#f0a868\" fill-opacity=\"0.55\" d=\"" + d + "\"/>\n");
  }

  // Corridors, sliced at the flight altitude.
  if (options.draw_corridors && options.max_corridors > 0) {
    std::vector<std::size_t> with;
    for (std::size_t i = 0; i < record.replans.size(); ++i)
      if (!record.replans[i].corridor.empty()) with.push_back(i);
    std::vector<std::size_t> every;
    for (std::size_t k = 0; k < with.size(); k += static_cast<std::size_t>(options.corridor_every))
      every.push_back(with[k]);
    svg.beginGroup("id=\"corridors\"");
    for (const std::size_t k : evenIndices(every.size(), static_cast<std::size_t>(options.max_corridors))) {
      const FlightReplan& rp = record.replans[every[k]];
      double z0 = options.slice_z;
      if (!std::isfinite(z0)) {
        const PointCloud& route = !rp.committed_route.empty() ? rp.committed_route : rp.whole_route;
        double sum = 0.0;
        int n = 0;
        for (const Vec3& p : route)
          if (p.allFinite()) sum += p.z(), ++n;
        z0 = n > 0 ? sum / n : record.start.z();
      }
      for (const Polytope& poly : rp.corridor) {
        const std::vector<Vec2> slice = polytopeSliceXY(poly, z0);
        // Unbounded slices (a corner at the clipping square) would cover the picture.
        bool bounded = !slice.empty();
        for (const Vec2& v : slice) bounded = bounded && v.cwiseAbs().maxCoeff() < 1e3;
        if (bounded) svg.polygon(slice, "#3498db", 0.05, "#2471a3", 0.02, 0.35);
      }
    }
    svg.endGroup();
  }

  // Committed routes.
  if (options.draw_routes && options.max_routes > 0) {
    std::vector<std::size_t> with;
    for (std::size_t i = 0; i < record.replans.size(); ++i)
      if (record.replans[i].committed_route.size() >= 2) with.push_back(i);
    svg.beginGroup("id=\"routes\"");
    for (const std::size_t k : evenIndices(with.size(), static_cast<std::size_t>(options.max_routes))) {
      const PointCloud& route = record.replans[with[k]].committed_route;
      std::vector<Vec2> xy;
      for (const std::size_t j : evenIndices(route.size(), static_cast<std::size_t>(options.max_route_points)))
        xy.push_back(route[j].head<2>());
      svg.polyline(xy, "#7d3c98", 0.04, 0.35);
    }
    svg.endGroup();
  }

  // The flown path, coloured by tracking error.
  double e_min = std::numeric_limits<double>::infinity(), e_max = 0.0;
  for (const std::size_t i : good) {
    const double e = pathError(record.samples[i]);
    e_min = std::min(e_min, e);
    e_max = std::max(e_max, e);
  }
  const double scale_lo = e_min;
  const double scale_hi = options.error_scale_max > 0.0 ? std::max(options.error_scale_max, scale_lo) : e_max;
  const auto unit = [&](double e) { return scale_hi > scale_lo ? (e - scale_lo) / (scale_hi - scale_lo) : 0.0; };
  svg.beginGroup("id=\"flown-path\"");
  const std::vector<std::size_t> picks =
      evenIndices(good.size(), static_cast<std::size_t>(options.max_path_segments) + 1);
  for (std::size_t k = 0; k + 1 < picks.size(); ++k) {
    const FlightSample& a = record.samples[good[picks[k]]];
    const FlightSample& b = record.samples[good[picks[k + 1]]];
    svg.line(a.p.head<2>(), b.p.head<2>(), errorColourScale(unit(pathError(a))), 0.12);
  }
  if (picks.size() == 1) {
    const FlightSample& a = record.samples[good[0]];
    svg.circle(a.p.head<2>(), 0.1, errorColourScale(0.0));
  }
  svg.endGroup();

  if (record.start.allFinite()) svg.circle(record.start.head<2>(), 0.35, "#2e86c1", "white", 0.05);
  if (record.goal.allFinite()) svg.circle(record.goal.head<2>(), 0.35, "#28b463", "white", 0.05);

  // Overlays in pixels: title, colour legend (top left), scale bar (bottom left).
  const double W = svg.widthPx(), H = svg.heightPx();
  const std::string title = options.title.empty() ? record.name : options.title;
  std::string o;
  o += "<g id=\"legend\" font-family=\"sans-serif\">\n";
  o += "<defs><linearGradient id=\"error-scale\" x1=\"0\" y1=\"0\" x2=\"1\" y2=\"0\">";
  for (int k = 0; k <= 8; ++k) {
    const double u = k / 8.0;
    o += "<stop offset=\"" + num(u, 3) + "\" stop-color=\"" + errorColourScale(u) + "\"/>";
  }
  o += "</linearGradient></defs>\n";
  const double bar_w = std::min(220.0, 0.4 * W), x0 = 12.0, y0 = 10.0;
  o += "<rect x=\"" + num(x0 - 6) + "\" y=\"" + num(y0 - 4) + "\" width=\"" + num(bar_w + 12) +
       "\" height=\"74\" fill=\"white\" fill-opacity=\"0.85\" stroke=\"#808080\" stroke-width=\"0.5\"/>\n";
  if (!title.empty())
    o += "<text x=\"" + num(x0) + "\" y=\"" + num(y0 + 12) + "\" font-size=\"12\" font-weight=\"bold\">" +
         escapeXml(title) + "</text>\n";
  o += "<text x=\"" + num(x0) + "\" y=\"" + num(y0 + 28) +
       "\" font-size=\"11\">tracking error |p - p_ref| [m]</text>\n";
  o += "<rect x=\"" + num(x0) + "\" y=\"" + num(y0 + 34) + "\" width=\"" + num(bar_w) +
       "\" height=\"12\" fill=\"url(#error-scale)\"/>\n";
  o += "<text id=\"legend-min\" x=\"" + num(x0) + "\" y=\"" + num(y0 + 60) + "\" font-size=\"11\">" +
       num(scale_lo) + "</text>\n";
  o += "<text id=\"legend-max\" x=\"" + num(x0 + bar_w) + "\" y=\"" + num(y0 + 60) +
       "\" font-size=\"11\" text-anchor=\"end\">" + num(scale_hi) + "</text>\n";
  // Scale bar: a nice length near a fifth of the width.
  const double len = niceStep((hi.x() - lo.x()) / 5.0, 1);
  const double sx = 16.0, sy = H - 18.0;
  o += "<rect x=\"" + num(sx - 6) + "\" y=\"" + num(sy - 20) + "\" width=\"" + num(len * ppm + 12) +
       "\" height=\"30\" fill=\"white\" fill-opacity=\"0.85\"/>\n";
  o += "<line x1=\"" + num(sx) + "\" y1=\"" + num(sy) + "\" x2=\"" + num(sx + len * ppm) + "\" y2=\"" + num(sy) +
       "\" stroke=\"black\" stroke-width=\"3\"/>\n";
  o += "<text x=\"" + num(sx + 0.5 * len * ppm) + "\" y=\"" + num(sy - 6) +
       "\" font-size=\"11\" text-anchor=\"middle\">" + num(len, stepDigits(len)) + " m</text>\n";
  const double caption_w = std::min(W, 520.0);
  o += "<rect x=\"" + num(W - caption_w) + "\" y=\"" + num(H - 22) + "\" width=\"" + num(caption_w) +
       "\" height=\"18\" fill=\"white\" fill-opacity=\"0.85\"/>\n";
  o += "<text x=\"" + num(W - 8) + "\" y=\"" + num(H - 8) +
       "\" font-size=\"10\" text-anchor=\"end\" fill=\"#404040\">start (blue), goal (green), committed routes "
       "(purple), corridors at flight altitude (blue), known map (orange)</text>\n";
  o += "</g>\n";
  svg.raw(o);
  return svg.str();
}

Check writeFlightTopViewSvg(const FlightRecord& record, const std::string& path, const FlightTopViewOptions& options) {
  Result<std::string> s = flightTopViewSvg(record, options);
  if (!s) return Error(s.status(), s.message());
  return detail::writeFileAtomically(path, *s);
}

namespace {

/// One curve of a panel: values per sample (NaN: left out), stroke, dashed or not.
struct Curve {
  std::vector<double> y;
  std::string colour;
  bool dashed{false};
  std::string label;
  double width{1.4};    ///< Stroke width [px].
  double opacity{1.0};  ///< Stroke opacity.
};

/// One panel at pixel rectangle (x0, y0, w, h): axes, ticks, labels, curves, legend.
std::string panelSvg(const std::string& id, const std::string& y_title, const std::vector<double>& t,
                     const std::vector<Curve>& curves, double t_lo, double t_hi, double x0, double y0, double w,
                     double h, bool time_labels, std::size_t max_points) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const Curve& c : curves)
    for (const double v : c.y)
      if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  if (!std::isfinite(lo)) lo = 0.0, hi = 1.0;
  if (hi - lo < 1e-9) lo -= 0.5, hi += 0.5;
  const double ystep = niceStep(hi - lo, 5);
  lo = std::floor(lo / ystep) * ystep;
  hi = std::ceil(hi / ystep) * ystep;
  const auto X = [&](double tt) { return x0 + (tt - t_lo) / (t_hi - t_lo) * w; };
  const auto Y = [&](double v) { return y0 + h - (v - lo) / (hi - lo) * h; };

  std::string s = "<g id=\"" + id + "\" font-family=\"sans-serif\" font-size=\"11\">\n";
  s += "<rect x=\"" + num(x0) + "\" y=\"" + num(y0) + "\" width=\"" + num(w) + "\" height=\"" + num(h) +
       "\" fill=\"none\" stroke=\"#404040\" stroke-width=\"1\"/>\n";
  const int yd = stepDigits(ystep);
  for (double v = lo; v <= hi + 1e-9 * ystep; v += ystep) {
    const double yy = Y(v);
    s += "<line x1=\"" + num(x0) + "\" y1=\"" + num(yy) + "\" x2=\"" + num(x0 + w) + "\" y2=\"" + num(yy) +
         "\" stroke=\"#e0e0e0\" stroke-width=\"0.8\"/>\n";
    s += "<line x1=\"" + num(x0 - 4) + "\" y1=\"" + num(yy) + "\" x2=\"" + num(x0) + "\" y2=\"" + num(yy) +
         "\" stroke=\"#404040\" stroke-width=\"1\"/>\n";
    s += "<text x=\"" + num(x0 - 6) + "\" y=\"" + num(yy + 4) + "\" text-anchor=\"end\">" +
         num(std::abs(v) < 1e-9 * ystep ? 0.0 : v, yd) + "</text>\n";
  }
  const double tstep = niceStep(t_hi - t_lo, 8);
  const int td = stepDigits(tstep);
  for (double tt = std::ceil(t_lo / tstep) * tstep; tt <= t_hi + 1e-9 * tstep; tt += tstep) {
    const double xx = X(tt);
    s += "<line x1=\"" + num(xx) + "\" y1=\"" + num(y0 + h) + "\" x2=\"" + num(xx) + "\" y2=\"" + num(y0 + h + 4) +
         "\" stroke=\"#404040\" stroke-width=\"1\"/>\n";
    if (time_labels)
      s += "<text x=\"" + num(xx) + "\" y=\"" + num(y0 + h + 16) + "\" text-anchor=\"middle\">" + num(tt, td) +
           "</text>\n";
  }
  s += "<text transform=\"translate(" + num(x0 - 48) + "," + num(y0 + 0.5 * h) +
       ") rotate(-90)\" text-anchor=\"middle\" font-size=\"12\">" + escapeXml(y_title) + "</text>\n";
  // Curves, thinned to max_points.
  for (const Curve& c : curves) {
    std::string pts;
    for (const std::size_t i : evenIndices(t.size(), max_points))
      if (std::isfinite(c.y[i])) pts += num(X(t[i])) + "," + num(Y(c.y[i])) + " ";
    s += "<polyline fill=\"none\" stroke=\"" + c.colour + "\" stroke-width=\"" + num(c.width) + "\"" +
         (c.opacity < 1.0 ? " stroke-opacity=\"" + num(c.opacity) + "\"" : std::string()) +
         (c.dashed ? std::string(" stroke-dasharray=\"5,3\"") : std::string()) + " points=\"" + pts + "\"/>\n";
  }
  // Legend at the right of the panel.
  double ly = y0 + 12.0;
  for (const Curve& c : curves) {
    const double lx = x0 + w + 12.0;
    s += "<line x1=\"" + num(lx) + "\" y1=\"" + num(ly - 4) + "\" x2=\"" + num(lx + 24) + "\" y2=\"" + num(ly - 4) +
         "\" stroke=\"" + c.colour + "\" stroke-width=\"" + num(std::max(1.6, c.width)) + "\"" +
         (c.dashed ? std::string(" stroke-dasharray=\"5,3\"") : std::string()) + "/>\n";
    s += "<text x=\"" + num(lx + 30) + "\" y=\"" + num(ly) + "\">" + escapeXml(c.label) + "</text>\n";
    ly += 16.0;
  }
  s += "</g>\n";
  return s;
}

}  // namespace

Result<std::string> flightTimeSeriesSvg(const std::vector<FlightLogSample>& log, const FlightTimeSeriesOptions& options) {
  if (Check c = options.validate(); !c) return Error(c.status(), c.message());
  std::vector<double> t;
  std::vector<Curve> dist(6), err(1), speed(1);
  static const char* const kAxis[] = {"x", "y", "z"};
  static const char* const kColour[] = {"#c0392b", "#27ae60", "#2e64c1"};
  for (int k = 0; k < 3; ++k) {
    dist[k].colour = dist[k + 3].colour = kColour[k];
    dist[k].label = std::string("n_f,") + kAxis[k] + " true";
    dist[k + 3].label = std::string("n_f,") + kAxis[k] + " estimated";
    dist[k + 3].dashed = true;
    // The true disturbance carries the wind's noise: drawn thin and translucent, so
    // that the (smoother) estimate drawn over it stays visible.
    dist[k].width = 1.0;
    dist[k].opacity = 0.45;
    dist[k + 3].width = 2.0;
  }
  err[0] = Curve{{}, "#8e44ad", false, "|p - p_ref|"};
  speed[0] = Curve{{}, "#2c3e50", false, "|v|"};
  for (const FlightLogSample& s : log) {
    if (!std::isfinite(s.t)) continue;
    t.push_back(s.t);
    for (int k = 0; k < 3; ++k) {
      dist[k].y.push_back(s.e_f_true[k]);
      dist[k + 3].y.push_back(s.e_f_est[k]);
    }
    err[0].y.push_back((s.p - s.p_ref).norm());  // NaN propagates: the point is left out
    speed[0].y.push_back(s.v.norm());
  }
  if (t.empty())
    return Error(Status::kInvalidArgument, log.empty() ? "flightTimeSeriesSvg: the log is empty"
                                                       : "flightTimeSeriesSvg: the log has no sample with a finite t");
  double t_lo = *std::min_element(t.begin(), t.end()), t_hi = *std::max_element(t.begin(), t.end());
  if (t_hi - t_lo < 1e-9) t_hi = t_lo + 1.0;

  const double W = options.width_px, ph = options.panel_height_px;
  const double left = 80.0, right = 170.0, top = 44.0, gap = 26.0, bottom = 52.0;
  const double pw = W - left - right;
  const double H = top + 3.0 * ph + 2.0 * gap + bottom;
  const std::size_t mp = static_cast<std::size_t>(options.max_points);
  std::string s = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" +
                  num(W) + "\" height=\"" + num(H) + "\" viewBox=\"0 0 " + num(W) + " " + num(H) + "\">\n" +
                  "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  s += "<text x=\"" + num(0.5 * W) + "\" y=\"24\" text-anchor=\"middle\" font-family=\"sans-serif\" font-size=\"15\" "
       "font-weight=\"bold\">" + escapeXml(options.title) + "</text>\n";
  s += panelSvg("panel-disturbance", "(a) n_f [m/s^2]", t, dist, t_lo, t_hi, left, top, pw, ph, false, mp);
  s += panelSvg("panel-error", "(b) position error [m]", t, err, t_lo, t_hi, left, top + ph + gap, pw, ph, false, mp);
  s += panelSvg("panel-speed", "(c) speed [m/s]", t, speed, t_lo, t_hi, left, top + 2.0 * (ph + gap), pw, ph, true,
                mp);
  s += "<text x=\"" + num(left + 0.5 * pw) + "\" y=\"" + num(H - 12) +
       "\" text-anchor=\"middle\" font-family=\"sans-serif\" font-size=\"12\">t [s]</text>\n";
  s += "</svg>\n";
  return s;
}

Result<std::string> flightTimeSeriesSvg(const FlightResult& result, const FlightTimeSeriesOptions& options) {
  return flightTimeSeriesSvg(result.log, options);
}

Result<std::string> flightTimeSeriesSvg(const FlightRecord& record, double mass, const FlightTimeSeriesOptions& options) {
  if (!(mass > 0.0) || !std::isfinite(mass))
    return Error(Status::kInvalidArgument, "flightTimeSeriesSvg: mass must be finite and > 0");
  std::vector<FlightLogSample> log(record.samples.size());
  for (std::size_t i = 0; i < log.size(); ++i) {
    const FlightSample& r = record.samples[i];
    log[i].t = r.t;
    log[i].p = r.p;
    log[i].v = r.v;
    log[i].q = r.q;
    log[i].p_ref = r.p_ref;
    log[i].e_f_true = r.e_f_true / mass;
    log[i].e_f_est = r.e_f_est / mass;
  }
  return flightTimeSeriesSvg(log, options);
}

Check writeFlightTimeSeriesSvg(const std::vector<FlightLogSample>& log, const std::string& path,
                               const FlightTimeSeriesOptions& options) {
  Result<std::string> s = flightTimeSeriesSvg(log, options);
  if (!s) return Error(s.status(), s.message());
  return detail::writeFileAtomically(path, *s);
}

}  // namespace kinojgm
