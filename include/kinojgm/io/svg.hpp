#pragma once
/// @file
/// A small SVG writer for top views (x right, y up) of worlds, maps and routes.

#include <string>
#include <vector>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"
#include "kinojgm/world/obstacle_world.hpp"

namespace kinojgm {

/// Builds an SVG document of a world-frame x-y region. Shapes are given in metres;
/// the writer flips y so that +y points up in the picture.
class SvgWriter {
 public:
  /// The picture shows [x_min, x_max] x [y_min, y_max] at `pixels_per_metre`.
  SvgWriter(const Vec2& min_xy, const Vec2& max_xy, double pixels_per_metre = 20.0);

  void circle(const Vec2& c, double r, const std::string& fill, const std::string& stroke = "none",
              double stroke_width = 0.0);
  void rect(const Vec2& min_xy, const Vec2& max_xy, const std::string& fill, const std::string& stroke = "none",
            double stroke_width = 0.0);
  /// An open polyline; `opacity` in [0, 1] is the stroke opacity. Non-finite points
  /// are skipped.
  void polyline(const std::vector<Vec2>& pts, const std::string& stroke, double stroke_width, double opacity = 1.0);
  /// A straight segment a-b; width in metres, `opacity` the stroke opacity.
  void line(const Vec2& a, const Vec2& b, const std::string& stroke, double stroke_width, double opacity = 1.0);
  /// A closed polygon (at least 3 finite points, otherwise nothing is drawn) with
  /// fill and stroke opacities in [0, 1].
  void polygon(const std::vector<Vec2>& pts, const std::string& fill, double fill_opacity,
               const std::string& stroke = "none", double stroke_width = 0.0, double stroke_opacity = 1.0);
  /// A label at p; font size in pixels. XML special characters are escaped.
  void text(const Vec2& p, const std::string& s, double font_px = 12.0, const std::string& fill = "black");

  /// Appends `fragment` verbatim (pixel coordinates, see toPixels()); the caller
  /// is responsible for it being well-formed SVG.
  void raw(const std::string& fragment);
  /// Opens a group `<g ...>` with the given attribute text (e.g. "opacity=\"0.5\"");
  /// close it with endGroup().
  void beginGroup(const std::string& attributes = "");
  void endGroup();
  /// The picture coordinates [px] of the world point xy [m].
  Vec2 toPixels(const Vec2& xy) const { return Vec2(px(xy.x()), py(xy.y())); }
  /// Picture width and height [px].
  double widthPx() const { return (max_.x() - min_.x()) * scale_; }
  double heightPx() const { return (max_.y() - min_.y()) * scale_; }
  /// Pixels per metre.
  double scale() const { return scale_; }

  /// The complete document.
  std::string str() const;
  /// Writes str() to `path`; kIoError if the file cannot be written.
  Check save(const std::string& path) const;

 private:
  double px(double x) const;
  double py(double y) const;
  Vec2 min_;
  Vec2 max_;
  double scale_;
  std::string body_;
};

/// `s` with the XML special characters < > & " escaped (text and attribute values).
std::string escapeXml(const std::string& s);

/// Draws the obstacles of `world` (cylinders as discs, boxes other than a floor as
/// rectangles) over its bounds.
void drawWorldTopView(SvgWriter& svg, const ObstacleWorld& world);

}  // namespace kinojgm
