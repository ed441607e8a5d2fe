#include "kinojgm/io/flight_json.hpp"

#include <cmath>
#include <exception>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>

#include "atomic_file.hpp"

namespace kinojgm {

namespace {

using nlohmann::json;

json vec(const Vec3& v) { return json::array({v.x(), v.y(), v.z()}); }

json route(const PointCloud& pts) {
  json a = json::array();
  for (const Vec3& p : pts) a.push_back(vec(p));
  return a;
}

// Voxel index of a centre on the grid of resolution `res` (voxel i covers
// [i res, (i + 1) res)); false when it does not fit an int.
bool voxelIndex(double c, double res, long long* i) {
  const double f = std::floor(c / res);
  if (!(std::fabs(f) < 2.0e9)) return false;
  *i = static_cast<long long>(f);
  return true;
}

// Reading: every accessor checks the type and names the member on failure, so a
// wrong document is reported as "samples[3].p: expected 3 numbers", not as the
// library's exception text.
struct Reader {
  std::string error;

  bool fail(const std::string& where, const std::string& what) {
    if (error.empty()) error = where + ": " + what;
    return false;
  }

  bool number(const json& j, const std::string& where, double* out) {
    if (!j.is_number()) return fail(where, "expected a number");
    const double x = j.get<double>();
    if (!std::isfinite(x)) return fail(where, "not a finite number");
    *out = x;
    return true;
  }

  template <int N>
  bool fixed(const json& j, const std::string& where, double* out) {
    if (!j.is_array() || j.size() != static_cast<std::size_t>(N))
      return fail(where, "expected " + std::to_string(N) + " numbers");
    for (int k = 0; k < N; ++k)
      if (!number(j[static_cast<std::size_t>(k)], where + "[" + std::to_string(k) + "]", out + k)) return false;
    return true;
  }

  bool vec3(const json& j, const std::string& where, Vec3* v) { return fixed<3>(j, where, v->data()); }

  bool string(const json& j, const std::string& where, std::string* s) {
    if (!j.is_string()) return fail(where, "expected a string");
    *s = j.get<std::string>();
    return true;
  }

  bool array(const json& j, const std::string& where) {
    if (!j.is_array()) return fail(where, "expected an array");
    return true;
  }

  // Optional member helpers: absent leaves the default.
  static const json* member(const json& obj, const char* key) {
    auto it = obj.find(key);
    return it == obj.end() ? nullptr : &*it;
  }

  bool optVec3(const json& obj, const char* key, const std::string& where, Vec3* v) {
    const json* m = member(obj, key);
    return m == nullptr || vec3(*m, where + "." + key, v);
  }

  bool optNumber(const json& obj, const char* key, const std::string& where, double* x) {
    const json* m = member(obj, key);
    return m == nullptr || number(*m, where + "." + key, x);
  }

  bool optString(const json& obj, const char* key, const std::string& where, std::string* s) {
    const json* m = member(obj, key);
    return m == nullptr || string(*m, where + "." + key, s);
  }

  bool object(const json& j, const std::string& where) {
    if (!j.is_object()) return fail(where, "expected an object");
    return true;
  }

  bool route(const json& obj, const char* key, const std::string& where, PointCloud* pts) {
    const json* m = member(obj, key);
    if (m == nullptr) return true;
    const std::string w = where + "." + key;
    if (!array(*m, w)) return false;
    pts->resize(m->size());
    for (std::size_t i = 0; i < m->size(); ++i)
      if (!vec3((*m)[i], w + "[" + std::to_string(i) + "]", &(*pts)[i])) return false;
    return true;
  }

  bool world(const json& w, FlightRecord* r) {
    if (!object(w, "world")) return false;
    const json* b = member(w, "bounds");
    if (b == nullptr) return fail("world.bounds", "missing");
    if (!object(*b, "world.bounds")) return false;
    const json* bmin = member(*b, "min");
    const json* bmax = member(*b, "max");
    if (bmin == nullptr) return fail("world.bounds.min", "missing");
    if (bmax == nullptr) return fail("world.bounds.max", "missing");
    if (!vec3(*bmin, "world.bounds.min", &r->bounds.min) || !vec3(*bmax, "world.bounds.max", &r->bounds.max))
      return false;
    r->floor_z = r->bounds.min.z();
    if (!optNumber(w, "floor_z", "world", &r->floor_z)) return false;
    if (const json* c = member(w, "cylinders")) {
      if (!array(*c, "world.cylinders")) return false;
      r->cylinders.resize(c->size());
      for (std::size_t i = 0; i < c->size(); ++i) {
        double v[5];
        if (!fixed<5>((*c)[i], "world.cylinders[" + std::to_string(i) + "]", v)) return false;
        r->cylinders[i] = Cylinder{Vec2(v[0], v[1]), v[2], v[3], v[4]};
      }
    }
    if (const json* c = member(w, "boxes")) {
      if (!array(*c, "world.boxes")) return false;
      r->boxes.resize(c->size());
      for (std::size_t i = 0; i < c->size(); ++i) {
        double v[6];
        if (!fixed<6>((*c)[i], "world.boxes[" + std::to_string(i) + "]", v)) return false;
        r->boxes[i] = Box{Vec3(v[0], v[1], v[2]), Vec3(v[3], v[4], v[5])};
      }
    }
    return true;
  }

  bool sample(const json& j, const std::string& w, FlightSample* s) {
    if (!object(j, w)) return false;
    const json* t = member(j, "t");
    if (t == nullptr) return fail(w + ".t", "missing");
    const json* p = member(j, "p");
    if (p == nullptr) return fail(w + ".p", "missing");
    if (!number(*t, w + ".t", &s->t) || !vec3(*p, w + ".p", &s->p)) return false;
    if (!optVec3(j, "v", w, &s->v) || !optVec3(j, "p_ref", w, &s->p_ref) || !optVec3(j, "e_f_true", w, &s->e_f_true) ||
        !optVec3(j, "e_f_est", w, &s->e_f_est) || !optNumber(j, "tracking_error", w, &s->tracking_error) ||
        !optString(j, "status", w, &s->status))
      return false;
    if (const json* q = member(j, "q")) {
      double c[4];
      if (!fixed<4>(*q, w + ".q", c)) return false;
      s->q = Quat(c[0], c[1], c[2], c[3]);
    }
    if (const json* c = member(j, "compute")) {
      const std::string wc = w + ".compute";
      if (!array(*c, wc)) return false;
      s->compute.resize(c->size());
      for (std::size_t i = 0; i < c->size(); ++i) {
        const json& e = (*c)[i];
        const std::string we = wc + "[" + std::to_string(i) + "]";
        if (!e.is_array() || e.size() != 2) return fail(we, "expected [name, seconds]");
        if (!string(e[0], we + "[0]", &s->compute[i].name) || !number(e[1], we + "[1]", &s->compute[i].seconds))
          return false;
      }
    }
    return true;
  }

  bool replan(const json& j, const std::string& w, FlightReplan* r) {
    if (!object(j, w)) return false;
    const json* t = member(j, "t");
    if (t == nullptr) return fail(w + ".t", "missing");
    if (!number(*t, w + ".t", &r->t) || !optString(j, "status", w, &r->status)) return false;
    if (!route(j, "global_route", w, &r->global_route) || !route(j, "whole_route", w, &r->whole_route) ||
        !route(j, "committed_route", w, &r->committed_route) || !route(j, "safe_route", w, &r->safe_route))
      return false;
    if (const json* c = member(j, "corridor")) {
      const std::string wc = w + ".corridor";
      if (!array(*c, wc)) return false;
      r->corridor.resize(c->size());
      for (std::size_t k = 0; k < c->size(); ++k) {
        const json& e = (*c)[k];
        const std::string we = wc + "[" + std::to_string(k) + "]";
        if (!object(e, we)) return false;
        const json* a = member(e, "A");
        const json* b = member(e, "b");
        if (a == nullptr) return fail(we + ".A", "missing");
        if (b == nullptr) return fail(we + ".b", "missing");
        if (!array(*a, we + ".A") || !array(*b, we + ".b")) return false;
        if (a->size() != b->size())
          return fail(we, "A has " + std::to_string(a->size()) + " rows but b has " + std::to_string(b->size()));
        Polytope& poly = r->corridor[k];
        poly.A.resize(static_cast<Eigen::Index>(a->size()), 3);
        poly.b.resize(static_cast<Eigen::Index>(b->size()));
        for (std::size_t i = 0; i < a->size(); ++i) {
          Vec3 row;
          if (!vec3((*a)[i], we + ".A[" + std::to_string(i) + "]", &row)) return false;
          poly.A.row(static_cast<Eigen::Index>(i)) = row.transpose();
          if (!number((*b)[i], we + ".b[" + std::to_string(i) + "]", &poly.b[static_cast<Eigen::Index>(i)]))
            return false;
        }
      }
    }
    return true;
  }

  bool map(const json& j, const std::string& w, double res, FlightMapSnapshot* m) {
    if (!object(j, w)) return false;
    const json* t = member(j, "t");
    if (t == nullptr) return fail(w + ".t", "missing");
    if (!number(*t, w + ".t", &m->t)) return false;
    const json* v = member(j, "voxels");
    if (v == nullptr) return true;
    const std::string wv = w + ".voxels";
    if (!array(*v, wv)) return false;
    if (v->size() % 3 != 0) return fail(wv, "length " + std::to_string(v->size()) + " is not a multiple of 3");
    m->occupied.resize(v->size() / 3);
    for (std::size_t i = 0; i < v->size(); ++i) {
      const json& e = (*v)[i];
      if (!e.is_number_integer()) return fail(wv + "[" + std::to_string(i) + "]", "expected an integer");
      m->occupied[i / 3][static_cast<Eigen::Index>(i % 3)] = (static_cast<double>(e.get<long long>()) + 0.5) * res;
    }
    return true;
  }

  bool document(const json& doc, FlightRecord* r) {
    if (!doc.is_object()) return fail("document", "expected a JSON object");
    const json* format = member(doc, "format");
    if (format == nullptr || !format->is_string() || format->get<std::string>() != "kinojgm-flight")
      return fail("format", "expected \"kinojgm-flight\" (is this a FLIGHT.json?)");
    const json* version = member(doc, "version");
    if (version == nullptr || !version->is_number_integer()) return fail("version", "expected an integer");
    const long long ver = version->get<long long>();
    if (ver < 1 || ver > kFlightJsonVersion)
      return fail("version", std::to_string(ver) + " is not supported (this reader knows 1.." +
                                 std::to_string(kFlightJsonVersion) + ")");
    const json* w = member(doc, "world");
    if (w == nullptr) return fail("world", "missing");
    if (!world(*w, r)) return false;
    if (!optString(doc, "name", "document", &r->name) || !optString(doc, "disturbance", "document", &r->disturbance) ||
        !optVec3(doc, "start", "document", &r->start) || !optVec3(doc, "goal", "document", &r->goal) ||
        !optNumber(doc, "map_resolution", "document", &r->map_resolution))
      return false;
    if (!(r->map_resolution > 0.0)) return fail("map_resolution", "must be > 0");
    if (const json* s = member(doc, "samples")) {
      if (!array(*s, "samples")) return false;
      r->samples.resize(s->size());
      for (std::size_t i = 0; i < s->size(); ++i)
        if (!sample((*s)[i], "samples[" + std::to_string(i) + "]", &r->samples[i])) return false;
    }
    if (const json* s = member(doc, "replans")) {
      if (!array(*s, "replans")) return false;
      r->replans.resize(s->size());
      for (std::size_t i = 0; i < s->size(); ++i)
        if (!replan((*s)[i], "replans[" + std::to_string(i) + "]", &r->replans[i])) return false;
    }
    if (const json* s = member(doc, "maps")) {
      if (!array(*s, "maps")) return false;
      r->maps.resize(s->size());
      for (std::size_t i = 0; i < s->size(); ++i)
        if (!map((*s)[i], "maps[" + std::to_string(i) + "]", r->map_resolution, &r->maps[i])) return false;
    }
    return true;
  }
};

Result<std::string> buildJson(const FlightRecord& r) {
  json doc = json::object();
  doc["format"] = "kinojgm-flight";
  doc["version"] = kFlightJsonVersion;
  doc["name"] = r.name;
  json world = json::object();
  world["bounds"] = json{{"min", vec(r.bounds.min)}, {"max", vec(r.bounds.max)}};
  world["floor_z"] = r.floor_z;
  json cyl = json::array();
  for (const Cylinder& c : r.cylinders)
    cyl.push_back(json::array({c.center_xy.x(), c.center_xy.y(), c.radius, c.z_min, c.z_max}));
  world["cylinders"] = std::move(cyl);
  json boxes = json::array();
  for (const Box& b : r.boxes)
    boxes.push_back(json::array({b.min.x(), b.min.y(), b.min.z(), b.max.x(), b.max.y(), b.max.z()}));
  world["boxes"] = std::move(boxes);
  doc["world"] = std::move(world);
  doc["start"] = vec(r.start);
  doc["goal"] = vec(r.goal);
  doc["disturbance"] = r.disturbance;
  doc["map_resolution"] = r.map_resolution;

  json samples = json::array();
  for (const FlightSample& s : r.samples) {
    json j = json::object();
    j["t"] = s.t;
    j["p"] = vec(s.p);
    j["v"] = vec(s.v);
    j["q"] = json::array({s.q.w(), s.q.x(), s.q.y(), s.q.z()});
    j["p_ref"] = vec(s.p_ref);
    j["tracking_error"] = s.tracking_error;
    j["e_f_true"] = vec(s.e_f_true);
    j["e_f_est"] = vec(s.e_f_est);
    json c = json::array();
    for (const StageTime& st : s.compute) c.push_back(json::array({st.name, st.seconds}));
    j["compute"] = std::move(c);
    j["status"] = s.status;
    samples.push_back(std::move(j));
  }
  doc["samples"] = std::move(samples);

  json replans = json::array();
  for (const FlightReplan& rp : r.replans) {
    json j = json::object();
    j["t"] = rp.t;
    j["status"] = rp.status;
    j["global_route"] = route(rp.global_route);
    j["whole_route"] = route(rp.whole_route);
    j["committed_route"] = route(rp.committed_route);
    j["safe_route"] = route(rp.safe_route);
    json corridor = json::array();
    for (const Polytope& poly : rp.corridor) {
      json a = json::array();
      json b = json::array();
      for (Eigen::Index i = 0; i < poly.A.rows(); ++i) {
        a.push_back(json::array({poly.A(i, 0), poly.A(i, 1), poly.A(i, 2)}));
        b.push_back(poly.b[i]);
      }
      corridor.push_back(json{{"A", std::move(a)}, {"b", std::move(b)}});
    }
    j["corridor"] = std::move(corridor);
    replans.push_back(std::move(j));
  }
  doc["replans"] = std::move(replans);

  json maps = json::array();
  for (std::size_t k = 0; k < r.maps.size(); ++k) {
    json vox = json::array();
    for (std::size_t i = 0; i < r.maps[k].occupied.size(); ++i) {
      for (int a = 0; a < 3; ++a) {
        long long idx = 0;
        if (!voxelIndex(r.maps[k].occupied[i][a], r.map_resolution, &idx))
          return Error(Status::kInvalidArgument, "maps[" + std::to_string(k) + "].occupied[" + std::to_string(i) +
                                                     "] is too far from the origin for a voxel index");
        vox.push_back(idx);
      }
    }
    maps.push_back(json{{"t", r.maps[k].t}, {"voxels", std::move(vox)}});
  }
  doc["maps"] = std::move(maps);
  return doc.dump();
}

}  // namespace

Result<std::string> flightJson(const FlightRecord& record) {
  if (Check c = record.validate(); !c) return Error(c.status(), "invalid flight record: " + c.message());
  try {
    return buildJson(record);
  } catch (const std::exception& e) {
    // Only std::bad_alloc or an invalid UTF-8 name can reach here.
    return Error(Status::kInvalidArgument, std::string("cannot encode the flight record: ") + e.what());
  }
}

Check writeFlightJson(const FlightRecord& record, const std::string& path) {
  Result<std::string> text = flightJson(record);
  if (!text) return Error(text.status(), text.message());
  return detail::writeFileAtomically(path, *text);
}

Check parseFlightJson(const std::string& text, FlightRecord* record) {
  if (record == nullptr) return Error(Status::kInvalidArgument, "parseFlightJson: record is null");
  try {
    json doc;
    try {
      doc = json::parse(text);
    } catch (const json::parse_error& e) {
      // e.what() carries the byte position and what was expected; a truncated file
      // reads "unexpected end of input".
      return Error(Status::kParseError, std::string("not valid JSON: ") + e.what());
    }
    FlightRecord r;
    Reader reader;
    if (!reader.document(doc, &r)) return Error(Status::kParseError, reader.error);
    if (Check c = r.validate(); !c) return c;
    *record = std::move(r);
    return ok();
  } catch (const std::exception& e) {
    return Error(Status::kParseError, std::string("cannot read the flight: ") + e.what());
  }
}

Check readFlightJson(const std::string& path, FlightRecord* record) {
  Result<std::string> text = detail::readWholeFile(path);
  if (!text) return Error(text.status(), text.message());
  if (Check c = parseFlightJson(*text, record); !c) return Error(c.status(), path + ": " + c.message());
  return ok();
}

}  // namespace kinojgm
