#include "kinojgm/corridor/corridor_options.hpp"

#include <cmath>

namespace kinojgm {

Check CorridorOptions::validate() const {
  auto bad = [](const char* m) { return Error(Status::kInvalidArgument, std::string("CorridorOptions: ") + m); };
  if (method != CorridorMethod::kLiu && method != CorridorMethod::kFiri) return bad("unknown method");
  if (max_faces < 6) return bad("max_faces must be >= 6 (the local box)");
  if (max_faces > 64) return bad("max_faces must be <= 64");
  if (!box_half_size.allFinite() || (box_half_size.array() <= 0.0).any())
    return bad("box_half_size must be finite and > 0 on every axis");
  if (!std::isfinite(margin) || margin < 0.0) return bad("margin must be finite and >= 0");
  if (!std::isfinite(max_segment_length) || max_segment_length <= 0.0)
    return bad("max_segment_length must be finite and > 0");
  if (!std::isfinite(max_chord_deviation) || max_chord_deviation <= 0.0)
    return bad("max_chord_deviation must be finite and > 0");
  if (!std::isfinite(sample_spacing) || sample_spacing <= 0.0) return bad("sample_spacing must be finite and > 0");
  if (!std::isfinite(overlap_radius) || overlap_radius < 0.0) return bad("overlap_radius must be finite and >= 0");
  if (max_box_shrinks < 0) return bad("max_box_shrinks must be >= 0");
  if (max_polytopes < 1) return bad("max_polytopes must be >= 1");
  if (firi_iterations < 1) return bad("firi_iterations must be >= 1");
  if (!std::isfinite(firi_volume_tolerance) || firi_volume_tolerance < 0.0)
    return bad("firi_volume_tolerance must be finite and >= 0");
  if (mvie_max_newton < 1) return bad("mvie_max_newton must be >= 1");
  if (std::isnan(time_budget)) return bad("time_budget must not be NaN");
  return ok();
}

}  // namespace kinojgm
