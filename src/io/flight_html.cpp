#include "kinojgm/io/flight_html.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <iterator>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "atomic_file.hpp"
#include "kinojgm/io/polytope_mesh.hpp"
#ifndef KINOJGM_HAVE_VIEWER
#define KINOJGM_HAVE_VIEWER 0
#endif
#if KINOJGM_HAVE_VIEWER
#include "viewer_assets.hpp"
#endif

namespace kinojgm {

Check ViewerOptions::validate() const {
  if (max_samples < 2) return Error(Status::kInvalidArgument, "ViewerOptions::max_samples must be >= 2");
  if (max_replans < 1) return Error(Status::kInvalidArgument, "ViewerOptions::max_replans must be >= 1");
  if (max_route_points < 2) return Error(Status::kInvalidArgument, "ViewerOptions::max_route_points must be >= 2");
  if (max_map_snapshots < 1) return Error(Status::kInvalidArgument, "ViewerOptions::max_map_snapshots must be >= 1");
  if (decimals < 1 || decimals > 9) return Error(Status::kInvalidArgument, "ViewerOptions::decimals must be in 1..9");
  return ok();
}

bool flightViewerAvailable() { return KINOJGM_HAVE_VIEWER != 0; }

#if KINOJGM_HAVE_VIEWER
namespace {

// Indices of at most `budget` elements of [0, n), evenly spread, first and last kept.
std::vector<std::size_t> thin(std::size_t n, std::size_t budget) {
  std::vector<std::size_t> idx;
  if (n == 0) return idx;
  if (n <= budget) {
    for (std::size_t i = 0; i < n; ++i) idx.push_back(i);
    return idx;
  }
  if (budget == 1) return {n - 1};
  for (std::size_t k = 0; k < budget; ++k) {
    const std::size_t i = (k * (n - 1) + (budget - 1) / 2) / (budget - 1);
    if (idx.empty() || i != idx.back()) idx.push_back(i);
  }
  return idx;
}

// Compact JSON text, written by hand: numbers with a fixed number of decimals,
// trailing zeros dropped.
class Out {
 public:
  explicit Out(int decimals) : decimals_(decimals) {}
  std::string s;

  void num(double x) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", decimals_, x);
    std::string t(buf);
    if (t.find('.') != std::string::npos) {
      while (!t.empty() && t.back() == '0') t.pop_back();
      if (!t.empty() && t.back() == '.') t.pop_back();
    }
    if (t == "-0") t = "0";
    s += t;
  }
  void integer(long long x) { s += std::to_string(x); }
  void str(const std::string& v) {
    s += '"';
    for (unsigned char c : v) {
      switch (c) {
        case '"': s += "\\\""; break;
        case '\\': s += "\\\\"; break;
        case '\n': s += "\\n"; break;
        case '\r': s += "\\r"; break;
        case '\t': s += "\\t"; break;
        case '<': s += "\\u003c"; break;  // never "</script>" inside the page
        case '>': s += "\\u003e"; break;
        case '&': s += "\\u0026"; break;
        default:
          if (c < 0x20) {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\u%04x", c);
            s += buf;
          } else {
            s += static_cast<char>(c);
          }
      }
    }
    s += '"';
  }
  void key(const char* k) {
    s += '"';
    s += k;
    s += "\":";
  }
  void vec(const Vec3& v) {
    s += '[';
    flat(v);
    s += ']';
  }
  // x,y,z without brackets.
  void flat(const Vec3& v) {
    num(v.x());
    s += ',';
    num(v.y());
    s += ',';
    num(v.z());
  }

 private:
  int decimals_;
};

void writeRoute(Out& o, const PointCloud& pts, std::size_t budget) {
  o.s += '[';
  bool first = true;
  for (std::size_t i : thin(pts.size(), budget)) {
    if (!first) o.s += ',';
    first = false;
    o.flat(pts[i]);
  }
  o.s += ']';
}

// Base64 of bytes (RFC 4648, with padding).
std::string base64(const std::vector<std::uint8_t>& in) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((in.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const std::uint32_t v = (std::uint32_t{in[i]} << 16) | (std::uint32_t{in[i + 1]} << 8) | in[i + 2];
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += kAlphabet[v & 63];
  }
  if (i + 1 == in.size()) {
    const std::uint32_t v = std::uint32_t{in[i]} << 16;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += "==";
  } else if (i + 2 == in.size()) {
    const std::uint32_t v = (std::uint32_t{in[i]} << 16) | (std::uint32_t{in[i + 1]} << 8);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += '=';
  }
  return out;
}

// The map snapshots as voxel-index sets relative to `origin`, each index packed in
// 48 bits (16 per axis) so that a snapshot is a sorted vector of keys.
struct MapCodec {
  Vec3i origin{Vec3i::Zero()};
  std::vector<std::vector<std::uint64_t>> sets;
  std::size_t dropped{0};  // voxels farther than 65535 voxels from the origin on an axis
};

MapCodec packMaps(const FlightRecord& r) {
  MapCodec m;
  const double res = r.map_resolution;
  Vec3i lo = Vec3i::Constant(std::numeric_limits<int>::max());
  bool any = false;
  for (const FlightMapSnapshot& snap : r.maps)
    for (const Vec3& c : snap.occupied)
      for (int a = 0; a < 3; ++a) {
        const double f = std::floor(c[a] / res);
        if (std::fabs(f) < 1e9) {
          lo[a] = std::min(lo[a], static_cast<int>(f));
          any = true;
        }
      }
  if (!any) lo.setZero();
  m.origin = lo;
  for (const FlightMapSnapshot& snap : r.maps) {
    std::vector<std::uint64_t> keys;
    keys.reserve(snap.occupied.size());
    for (const Vec3& c : snap.occupied) {
      std::uint64_t key = 0;
      bool fits = true;
      for (int a = 0; a < 3; ++a) {
        const double f = std::floor(c[a] / res) - lo[a];
        if (!(f >= 0.0 && f <= 65535.0)) {
          fits = false;
          break;
        }
        key = (key << 16) | static_cast<std::uint64_t>(f);
      }
      if (fits) {
        keys.push_back(key);
      } else {
        ++m.dropped;
      }
    }
    std::sort(keys.begin(), keys.end());
    keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
    m.sets.push_back(std::move(keys));
  }
  return m;
}

std::string encodeKeys(const std::vector<std::uint64_t>& keys) {
  std::vector<std::uint8_t> bytes;
  bytes.reserve(keys.size() * 6);
  for (std::uint64_t k : keys)
    for (int a = 2; a >= 0; --a) {
      const std::uint16_t v = static_cast<std::uint16_t>((k >> (16 * a)) & 0xffffu);
      bytes.push_back(static_cast<std::uint8_t>(v & 0xffu));  // little endian
      bytes.push_back(static_cast<std::uint8_t>(v >> 8));
    }
  return base64(bytes);
}

// The chosen snapshots as [{"t":..,"a":"<added>","r":"<removed>"}, ...] relative to the
// previous chosen one (the first relative to the empty map).
std::string encodeMaps(const FlightRecord& r, const MapCodec& m, const std::vector<std::size_t>& chosen, Out& fmt) {
  Out o = fmt;
  o.s.clear();
  o.s += '[';
  const std::vector<std::uint64_t> empty;
  const std::vector<std::uint64_t>* prev = &empty;
  std::vector<std::uint64_t> added, removed;
  for (std::size_t n = 0; n < chosen.size(); ++n) {
    const std::vector<std::uint64_t>& cur = m.sets[chosen[n]];
    added.clear();
    removed.clear();
    std::set_difference(cur.begin(), cur.end(), prev->begin(), prev->end(), std::back_inserter(added));
    std::set_difference(prev->begin(), prev->end(), cur.begin(), cur.end(), std::back_inserter(removed));
    if (n > 0) o.s += ',';
    o.s += "{\"t\":";
    o.num(r.maps[chosen[n]].t);
    o.s += ",\"n\":";
    o.integer(static_cast<long long>(cur.size()));
    o.s += ",\"a\":\"" + encodeKeys(added) + "\",\"r\":\"" + encodeKeys(removed) + "\"}";
    prev = &cur;
  }
  o.s += ']';
  return o.s;
}

std::string displayData(const FlightRecord& r, const ViewerOptions& opt) {
  Out o(opt.decimals);
  o.s.reserve(1 << 20);
  o.s += '{';
  o.key("version");
  o.integer(1);
  o.s += ',';
  o.key("name");
  o.str(opt.title.empty() ? r.name : opt.title);
  o.s += ',';
  o.key("disturbance");
  o.str(r.disturbance);
  o.s += ',';
  o.key("res");
  o.num(r.map_resolution);
  o.s += ',';
  o.key("bounds");
  o.s += '[';
  o.flat(r.bounds.min);
  o.s += ',';
  o.flat(r.bounds.max);
  o.s += "],";
  o.key("floor_z");
  o.num(r.floor_z);
  o.s += ',';
  o.key("start");
  o.vec(r.start);
  o.s += ',';
  o.key("goal");
  o.vec(r.goal);
  o.s += ',';
  o.key("cyl");
  o.s += '[';
  for (std::size_t i = 0; i < r.cylinders.size(); ++i) {
    const Cylinder& c = r.cylinders[i];
    if (i) o.s += ',';
    o.s += '[';
    o.num(c.center_xy.x());
    o.s += ',';
    o.num(c.center_xy.y());
    o.s += ',';
    o.num(c.radius);
    o.s += ',';
    o.num(c.z_min);
    o.s += ',';
    o.num(c.z_max);
    o.s += ']';
  }
  o.s += "],";
  o.key("box");
  o.s += '[';
  for (std::size_t i = 0; i < r.boxes.size(); ++i) {
    if (i) o.s += ',';
    o.s += '[';
    o.flat(r.boxes[i].min);
    o.s += ',';
    o.flat(r.boxes[i].max);
    o.s += ']';
  }
  o.s += "],";

  // Samples, as columns.
  const std::vector<std::size_t> si = thin(r.samples.size(), opt.max_samples);
  std::vector<std::string> stage_names;
  std::map<std::string, std::size_t> stage_index;
  std::vector<std::string> status_names;
  std::map<std::string, std::size_t> status_index;
  for (std::size_t i : si) {
    for (const StageTime& st : r.samples[i].compute)
      if (stage_index.emplace(st.name, stage_names.size()).second) stage_names.push_back(st.name);
    if (status_index.emplace(r.samples[i].status, status_names.size()).second)
      status_names.push_back(r.samples[i].status);
  }
  o.key("samples");
  o.s += '{';
  o.key("count");
  o.integer(static_cast<long long>(r.samples.size()));
  auto column = [&](const char* name, auto&& write) {
    o.s += ',';
    o.key(name);
    o.s += '[';
    bool first = true;
    for (std::size_t i : si) {
      if (!first) o.s += ',';
      first = false;
      write(r.samples[i]);
    }
    o.s += ']';
  };
  column("t", [&](const FlightSample& s) { o.num(s.t); });
  column("p", [&](const FlightSample& s) { o.flat(s.p); });
  column("v", [&](const FlightSample& s) { o.flat(s.v); });
  {
    Out q(6);  // unit quaternions need more than millimetre precision
    column("q", [&](const FlightSample& s) {
      const Quat n = s.q.norm() > 0.0 ? s.q.normalized() : Quat::Identity();
      q.s.clear();
      q.num(n.w());
      q.s += ',';
      q.num(n.x());
      q.s += ',';
      q.num(n.y());
      q.s += ',';
      q.num(n.z());
      o.s += q.s;
    });
  }
  column("p_ref", [&](const FlightSample& s) { o.flat(s.p_ref); });
  column("err", [&](const FlightSample& s) { o.num(s.tracking_error); });
  column("ef_true", [&](const FlightSample& s) { o.flat(s.e_f_true); });
  column("ef_est", [&](const FlightSample& s) { o.flat(s.e_f_est); });
  column("status", [&](const FlightSample& s) { o.integer(static_cast<long long>(status_index[s.status])); });
  if (stage_names.empty()) {
    o.s += ",\"compute\":[]";
  } else {
    Out c(6);  // compute times: microseconds
    column("compute", [&](const FlightSample& s) {
      std::vector<double> row(stage_names.size(), -1.0);
      for (const StageTime& st : s.compute) row[stage_index[st.name]] = st.seconds;
      for (std::size_t k = 0; k < row.size(); ++k) {
        if (k) o.s += ',';
        c.s.clear();
        c.num(row[k]);
        o.s += c.s;
      }
    });
  }
  o.s += ',';
  o.key("status_names");
  o.s += '[';
  for (std::size_t k = 0; k < status_names.size(); ++k) {
    if (k) o.s += ',';
    o.str(status_names[k]);
  }
  o.s += "],";
  o.key("stage_names");
  o.s += '[';
  for (std::size_t k = 0; k < stage_names.size(); ++k) {
    if (k) o.s += ',';
    o.str(stage_names[k]);
  }
  o.s += "]},";

  // Replans, with the corridors as meshes.
  const std::vector<std::size_t> ri = thin(r.replans.size(), opt.max_replans);
  o.key("replans");
  o.s += '{';
  o.key("count");
  o.integer(static_cast<long long>(r.replans.size()));
  o.s += ',';
  o.key("list");
  o.s += '[';
  bool first = true;
  for (std::size_t i : ri) {
    const FlightReplan& rp = r.replans[i];
    if (!first) o.s += ',';
    first = false;
    o.s += '{';
    o.key("t");
    o.num(rp.t);
    o.s += ',';
    o.key("status");
    o.str(rp.status);
    o.s += ',';
    o.key("global");
    writeRoute(o, rp.global_route, opt.max_route_points);
    o.s += ',';
    o.key("whole");
    writeRoute(o, rp.whole_route, opt.max_route_points);
    o.s += ',';
    o.key("committed");
    writeRoute(o, rp.committed_route, opt.max_route_points);
    o.s += ',';
    o.key("safe");
    writeRoute(o, rp.safe_route, opt.max_route_points);
    o.s += ',';
    o.key("corridor");
    o.s += '[';
    for (std::size_t k = 0; k < rp.corridor.size(); ++k) {
      const PolytopeMesh mesh = polytopeMesh(rp.corridor[k]);
      if (k) o.s += ',';
      o.s += "{\"v\":[";
      for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
        if (v) o.s += ',';
        o.flat(mesh.vertices[v]);
      }
      o.s += "],\"f\":[";
      for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
        if (f) o.s += ',';
        o.integer(mesh.triangles[f][0]);
        o.s += ',';
        o.integer(mesh.triangles[f][1]);
        o.s += ',';
        o.integer(mesh.triangles[f][2]);
      }
      o.s += "]}";
    }
    o.s += "]}";
  }
  o.s += "]},";

  // Map snapshots: halve their number until the encoding fits the budget.
  const MapCodec codec = packMaps(r);
  std::size_t budget = std::min(opt.max_map_snapshots, r.maps.size());
  std::string maps;
  std::vector<std::size_t> chosen;
  for (;;) {
    chosen = thin(r.maps.size(), std::max<std::size_t>(budget, 1));
    maps = encodeMaps(r, codec, chosen, o);
    if (maps.size() <= opt.max_map_bytes || budget <= 1) break;
    budget /= 2;
  }
  o.key("maps");
  o.s += '{';
  o.key("count");
  o.integer(static_cast<long long>(r.maps.size()));
  o.s += ',';
  o.key("shown");
  o.integer(static_cast<long long>(r.maps.empty() ? 0 : chosen.size()));
  o.s += ',';
  o.key("dropped_voxels");
  o.integer(static_cast<long long>(codec.dropped));
  o.s += ',';
  o.key("origin");
  o.s += '[';
  o.integer(codec.origin.x());
  o.s += ',';
  o.integer(codec.origin.y());
  o.s += ',';
  o.integer(codec.origin.z());
  o.s += "],";
  o.key("list");
  o.s += r.maps.empty() ? std::string("[]") : maps;
  o.s += "}}";
  return o.s;
}

}  // namespace
#endif  // KINOJGM_HAVE_VIEWER

Result<std::string> flightHtml(const FlightRecord& record, const ViewerOptions& options) {
  if (Check c = options.validate(); !c) return Error(c.status(), c.message());
  if (Check c = record.validate(); !c) return Error(c.status(), "invalid flight record: " + c.message());
#if KINOJGM_HAVE_VIEWER
  try {
    const std::string tpl = detail::viewerTemplateHtml();
    const std::string title = options.title.empty() ? record.name : options.title;
    std::string safe_title;
    for (char ch : title.empty() ? std::string("kinojgm flight") : title) {
      switch (ch) {
        case '<': safe_title += "&lt;"; break;
        case '>': safe_title += "&gt;"; break;
        case '&': safe_title += "&amp;"; break;
        case '"': safe_title += "&quot;"; break;
        default: safe_title += ch;
      }
    }
    // Placeholders are replaced in the template only, never inside inserted text.
    const std::pair<const char*, std::string> parts[] = {
        {"@KV_TITLE@", safe_title},
        {"@KV_THREE_VERSION@", detail::viewerThreeVersion()},
        {"@KV_THREE@", detail::viewerThreeJs()},
        {"@KV_ORBIT@", detail::viewerOrbitControlsJs()},
        {"@KV_DATA@", displayData(record, options)},
        {"@KV_SCRIPT@", detail::viewerScriptJs()},
    };
    std::string html;
    std::size_t pos = 0;
    for (;;) {
      std::size_t best = std::string::npos;
      const std::pair<const char*, std::string>* which = nullptr;
      for (const auto& p : parts) {
        const std::size_t at = tpl.find(p.first, pos);
        if (at < best) {
          best = at;
          which = &p;
        }
      }
      if (which == nullptr) break;
      html.append(tpl, pos, best - pos);
      html += which->second;
      pos = best + std::char_traits<char>::length(which->first);
    }
    html.append(tpl, pos, std::string::npos);
    return html;
  } catch (const std::exception& e) {
    return Error(Status::kIoError, std::string("cannot build the flight viewer page: ") + e.what());
  }
#else
  return Error(Status::kIoError,
               "kinojgm was built without the flight viewer (KINOJGM_VIEWER=OFF: node and npm were not found "
               "when it was configured)");
#endif
}

Check writeFlightHtml(const FlightRecord& record, const std::string& path, const ViewerOptions& options) {
  Result<std::string> html = flightHtml(record, options);
  if (!html) return Error(html.status(), html.message());
  return detail::writeFileAtomically(path, *html);
}

}  // namespace kinojgm
