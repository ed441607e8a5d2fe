#include "kinojgm/io/svg.hpp"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <sstream>

namespace kinojgm {

namespace {
std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.2f", v);
  return buf;
}
}  // namespace

std::string escapeXml(const std::string& s) {
  std::string out;
  for (const char c : s) {
    switch (c) {
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '&': out += "&amp;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

SvgWriter::SvgWriter(const Vec2& min_xy, const Vec2& max_xy, double pixels_per_metre)
    : min_(min_xy), max_(max_xy), scale_(pixels_per_metre > 0.0 ? pixels_per_metre : 20.0) {}

double SvgWriter::px(double x) const { return (x - min_.x()) * scale_; }
double SvgWriter::py(double y) const { return (max_.y() - y) * scale_; }

void SvgWriter::circle(const Vec2& c, double r, const std::string& fill, const std::string& stroke,
                       double stroke_width) {
  body_ += "<circle cx=\"" + fmt(px(c.x())) + "\" cy=\"" + fmt(py(c.y())) + "\" r=\"" + fmt(r * scale_) +
           "\" fill=\"" + escapeXml(fill) + "\" stroke=\"" + escapeXml(stroke) + "\" stroke-width=\"" +
           fmt(stroke_width * scale_) + "\"/>\n";
}

void SvgWriter::rect(const Vec2& lo, const Vec2& hi, const std::string& fill, const std::string& stroke,
                     double stroke_width) {
  body_ += "<rect x=\"" + fmt(px(lo.x())) + "\" y=\"" + fmt(py(hi.y())) + "\" width=\"" +
           fmt((hi.x() - lo.x()) * scale_) + "\" height=\"" + fmt((hi.y() - lo.y()) * scale_) + "\" fill=\"" +
           escapeXml(fill) + "\" stroke=\"" + escapeXml(stroke) + "\" stroke-width=\"" + fmt(stroke_width * scale_) +
           "\"/>\n";
}

void SvgWriter::polyline(const std::vector<Vec2>& pts, const std::string& stroke, double stroke_width,
                         double opacity) {
  std::string points;
  for (const Vec2& p : pts)
    if (p.allFinite()) points += fmt(px(p.x())) + "," + fmt(py(p.y())) + " ";
  if (points.empty()) return;
  body_ += "<polyline fill=\"none\" stroke=\"" + escapeXml(stroke) + "\" stroke-width=\"" +
           fmt(stroke_width * scale_) + "\"";
  if (opacity < 1.0) body_ += " stroke-opacity=\"" + fmt(std::max(0.0, opacity)) + "\"";
  body_ += " points=\"" + points + "\"/>\n";
}

void SvgWriter::line(const Vec2& a, const Vec2& b, const std::string& stroke, double stroke_width, double opacity) {
  if (!a.allFinite() || !b.allFinite()) return;
  body_ += "<line x1=\"" + fmt(px(a.x())) + "\" y1=\"" + fmt(py(a.y())) + "\" x2=\"" + fmt(px(b.x())) +
           "\" y2=\"" + fmt(py(b.y())) + "\" stroke=\"" + escapeXml(stroke) + "\" stroke-width=\"" +
           fmt(stroke_width * scale_) + "\" stroke-linecap=\"round\"";
  if (opacity < 1.0) body_ += " stroke-opacity=\"" + fmt(std::max(0.0, opacity)) + "\"";
  body_ += "/>\n";
}

void SvgWriter::polygon(const std::vector<Vec2>& pts, const std::string& fill, double fill_opacity,
                        const std::string& stroke, double stroke_width, double stroke_opacity) {
  std::string points;
  int n = 0;
  for (const Vec2& p : pts)
    if (p.allFinite()) {
      points += fmt(px(p.x())) + "," + fmt(py(p.y())) + " ";
      ++n;
    }
  if (n < 3) return;
  body_ += "<polygon fill=\"" + escapeXml(fill) + "\" fill-opacity=\"" + fmt(std::clamp(fill_opacity, 0.0, 1.0)) +
           "\" stroke=\"" + escapeXml(stroke) + "\" stroke-width=\"" + fmt(stroke_width * scale_) +
           "\" stroke-opacity=\"" + fmt(std::clamp(stroke_opacity, 0.0, 1.0)) + "\" points=\"" + points + "\"/>\n";
}

void SvgWriter::raw(const std::string& fragment) { body_ += fragment; }

void SvgWriter::beginGroup(const std::string& attributes) {
  body_ += attributes.empty() ? std::string("<g>\n") : "<g " + attributes + ">\n";
}

void SvgWriter::endGroup() { body_ += "</g>\n"; }

void SvgWriter::text(const Vec2& p, const std::string& s, double font_px, const std::string& fill) {
  body_ += "<text x=\"" + fmt(px(p.x())) + "\" y=\"" + fmt(py(p.y())) + "\" font-size=\"" + fmt(font_px) +
           "\" font-family=\"sans-serif\" fill=\"" + escapeXml(fill) + "\">" + escapeXml(s) + "</text>\n";
}

std::string SvgWriter::str() const {
  const double w = (max_.x() - min_.x()) * scale_, h = (max_.y() - min_.y()) * scale_;
  std::string head = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" +
                     fmt(w) + "\" height=\"" + fmt(h) + "\" viewBox=\"0 0 " + fmt(w) + " " + fmt(h) + "\">\n" +
                     "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  return head + body_ + "</svg>\n";
}

Check SvgWriter::save(const std::string& path) const {
  std::ofstream f(path);
  if (!f) return Error(Status::kIoError, "SvgWriter: cannot open " + path);
  f << str();
  if (!f) return Error(Status::kIoError, "SvgWriter: cannot write " + path);
  return ok();
}

void drawWorldTopView(SvgWriter& svg, const ObstacleWorld& world) {
  const Aabb& b = world.bounds();
  svg.rect(b.min.head<2>(), b.max.head<2>(), "#f8f8f8", "#404040", 0.05);
  for (const Box& box : world.boxes()) {
    // A floor (top face at the bottom of the bounds) would hide everything.
    if (box.max.z() <= b.min.z()) continue;
    svg.rect(box.min.head<2>(), box.max.head<2>(), "#8a8a8a");
  }
  for (const Cylinder& c : world.cylinders()) svg.circle(c.center_xy, c.radius, "#3d6b35");
}

}  // namespace kinojgm
