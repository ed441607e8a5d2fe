#pragma once
/// @file
/// FLIGHT.json: the file format of a FlightRecord, written and read without
/// exceptions (nlohmann-json inside the library; nothing of it is in this header).
///
/// ## FLIGHT.json, format version 1
///
/// One JSON object; SI units, world frame ENU (z up); vectors are arrays
/// `[x, y, z]`, quaternions `[w, x, y, z]` (Hamilton, q_W_B).
///
/// ```
/// {
///   "format": "kinojgm-flight",          required, exactly this string
///   "version": 1,                        required; readers accept versions <= theirs
///   "name": "kinojgm seed 3",            optional, default ""
///   "world": {                           required
///     "bounds": {"min": [x,y,z], "max": [x,y,z]},   required
///     "floor_z": 0.0,                    optional, default bounds.min.z
///     "cylinders": [[cx, cy, radius, z_min, z_max], ...],      optional
///     "boxes": [[min_x, min_y, min_z, max_x, max_y, max_z], ...]   optional
///   },
///   "start": [x,y,z], "goal": [x,y,z],   optional, default the origin
///   "disturbance": "wind [-1,2,0] m/s^2",  optional, default ""
///   "map_resolution": 0.1,               optional, default 0.1; > 0 [m]
///   "samples": [{                        optional, default []; increasing t
///       "t": 0.05,                       required [s]
///       "p": [x,y,z],                    required [m]
///       "v": [x,y,z], "q": [w,x,y,z], "p_ref": [x,y,z],   optional (0, identity, 0)
///       "tracking_error": 0.02,          optional, default 0 [m]
///       "e_f_true": [x,y,z], "e_f_est": [x,y,z],          optional, default 0 [N]
///       "compute": [["search", 0.012], ["mpc", 0.003]],   optional [s]
///       "status": "Ok"                   optional, default ""
///   }, ...],
///   "replans": [{                        optional, default []; increasing t
///       "t": 1.25, "status": "Ok",       t required
///       "global_route": [[x,y,z], ...], "whole_route": [...],
///       "committed_route": [...], "safe_route": [...],    optional polylines [m]
///       "corridor": [{"A": [[ax,ay,az], ...], "b": [b0, ...]}, ...]   optional
///   }, ...],
///   "maps": [{                           optional, default []; increasing t
///       "t": 1.0,                        required [s]
///       "voxels": [ix,iy,iz, ix,iy,iz, ...]   occupied voxel indices, flat: the
///                                        voxel's centre is (i + 0.5) * map_resolution
///   }, ...]
/// }
/// ```
///
/// Readers ignore members they do not know, so a later minor addition stays readable
/// by this version; a change that breaks that raises "version".

#include <string>

#include "kinojgm/core/result.hpp"
#include "kinojgm/io/flight_record.hpp"

namespace kinojgm {

/// The FLIGHT.json format version this build writes, and the newest it reads.
inline constexpr int kFlightJsonVersion = 1;

/// The FLIGHT.json document of `record` (see the file comment). kInvalidArgument with
/// FlightRecord::validate()'s message for an invalid record.
Result<std::string> flightJson(const FlightRecord& record);

/// Writes flightJson(record) to `path`. The file appears complete or not at all: it is
/// written next to `path` under a temporary name and renamed. kInvalidArgument for an
/// invalid record; kIoError (naming the path) when it cannot be written.
Check writeFlightJson(const FlightRecord& record, const std::string& path);

/// Parses a FLIGHT.json document. kParseError for text that is not JSON (with line and
/// column), truncated, of another format or a newer version, or with a member of the
/// wrong type or size (the message names it, e.g. "samples[3].p: expected 3 numbers");
/// kInvalidArgument when it parses but FlightRecord::validate() rejects it. `record`
/// is written only on success. Never throws.
Check parseFlightJson(const std::string& text, FlightRecord* record);

/// Reads and parses the file at `path`: kIoError when it cannot be read, otherwise as
/// parseFlightJson(), with the path in the message.
Check readFlightJson(const std::string& path, FlightRecord* record);

}  // namespace kinojgm
