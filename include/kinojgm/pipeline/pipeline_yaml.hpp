#pragma once
/// @file
/// PipelineOptions to and from YAML (yaml-cpp, linked privately by the library).
///
/// ## Format
///
/// A file is one YAML mapping whose keys are the members of PipelineOptions, and
/// whose nested mappings are the members of the nested options structs, each key
/// spelled exactly as the C++ member (snake_case): `search.kino_jss.tau` is
/// PipelineOptions::search.kino_jss.tau. Any subset of keys may be given; a key that
/// is absent keeps its value in the base, which is PipelineOptions{} (= kinojgmPreset())
/// unless the optional top-level key `preset` names another one:
///
///     preset: wu2021          # kinojgm | wu2021 | zhou_gpmpc: the base, applied first
///     control_period: 0.05    # every other key then overrides the base
///     mpc: {dt: 0.05}
///     search:
///       v_max: 3.0
///       kino_jss: {tau: 0.5, seed: 7}
///     local:
///       bounds: {min: [-20, -20, 0], max: [20, 20, 5]}
///
/// Values:
/// - double: a YAML number (`3`, `3.0`, `-1.5e-3`, `.inf`, `-.inf`, `.nan`); quoted
///   strings are not numbers.
/// - integer fields (int, std::size_t, std::uint64_t): a decimal integer within the
///   field's range (`3.0` and `1e3` are refused: they are not integers).
/// - bool: `true` / `false` (also `True`, `TRUE`, `False`, `FALSE`).
/// - enums: their lower-case stable name (e.g. `planner: kino_rs`, `controller: nmpc`,
///   `disturbance: imu_filter`, `search.kino_rs.limit_norm: per_axis`,
///   `map.stencil: voxel_gap | centre_distance`, `map.ray_kernel: auto | scalar | avx2`,
///   `mpc.qp.kernel: portable | auto | avx2`,
///   `corridor.method: liu`, `residual.frame: body | world`,
///   `residual.inputs: velocity | axis_velocity`, `residual.nominal.layout: x | plus`,
///   `residual.hyper.algorithm: lbfgs | slsqp | mma | tnewton | bobyqa | nelder_mead`,
///   `residual.sparse.selection: greedy_variance | kmeans++ | distance_maximizing | random`,
///   `residual.sparse.approximation: fitc | dtc | subset_of_data`,
///   `camera.model: pinhole | spherical`).
/// - Vec3: a sequence of 3 numbers `[x, y, z]`; the quaternion camera.q_B_S: a sequence
///   of 4 numbers `[w, x, y, z]`.
/// - A nested struct: a mapping (an empty value, `search:`, keeps every default).
///
/// Not in the file: ResidualModelOptions::residual.hyper.progress (a callback), and
/// static constants such as MpcOptions::kMaxHorizon.
///
/// An empty file (or one with only comments) gives the base, PipelineOptions{}.
///
/// ## Errors
///
/// Nothing throws; every failure is a Result with a message of the form
///
///     <source>:<line>: <key path>: <what>
///
/// with the 1-based line of the offending key or value, e.g.
///
///     my.yaml:4: search.kino_jss.tau: expected a number, got 'fast'
///     my.yaml:2: search.kino_jss.tua: unknown key (expected one of: tau, w_time, ...)
///     my.yaml:7: map.window_size: expected a sequence of 3 numbers [x, y, z], got 2
///     my.yaml:3: planner: unknown value 'astar' (expected one of: kino_jss, kino_rs)
///     my.yaml:5: camera.width: integer 99999999999 out of range [-2147483648, 2147483647]
///     my.yaml:4: search.kino_jss.tau: invalid value: PipelineOptions.search: KinoJssParams:
///                tau must be finite and > 0
///     my.yaml:2: could not parse YAML: end of map flow not found
///     my.yaml: cannot open the file for reading
///
/// - kParseError: not YAML (the parser's line), a top level that is not a mapping,
///   wrong types (a string or map where a number is expected, a map where a sequence is,
///   a scalar where a map is), integers out of range, duplicate keys.
/// - kInvalidArgument: unknown keys, wrong sequence lengths, unknown enum or preset
///   names, and values that fail PipelineOptions::validate(). For the latter the
///   message carries validate()'s own text after the key (of those the file sets) to
///   blame: one without which validate() no longer fails with that message, found by
///   re-applying the file without each key in turn, the keys the message names first,
///   each group in file order (so `control_period: 0.1` alone is blamed for
///   "mpc.dt must equal control_period").
/// - When several keys are wrong, the one earliest in the file is reported, followed
///   by "(and N more errors)".
/// - kIoError: loadPipelineOptions() / savePipelineOptions() cannot open, read or
///   write the file.
///
/// ## Round trip
///
/// toYaml() writes every key (so a saved file lists every option with its value),
/// doubles in the shortest form that reads back to the same bits, integers as
/// integers, under a comment header. parsePipelineOptions(toYaml(o)) equals o field
/// by field for every valid o.
///
/// The presets are also files: configs/kinojgm.yaml, wu2021.yaml, zhou_gpmpc.yaml at
/// the repository root, installed to <prefix>/share/kinojgm/configs/ and copied to
/// <build>/configs/.

#include <string>

#include "kinojgm/core/result.hpp"
#include "kinojgm/pipeline/pipeline_options.hpp"

namespace kinojgm {

/// Parses PipelineOptions from YAML text (see the file comment for the format).
/// `source_name` prefixes every message (a file name, or "<string>").
/// @return the options, validated; kParseError / kInvalidArgument with
///         "<source>:<line>: <key path>: <what>" otherwise.
Result<PipelineOptions> parsePipelineOptions(const std::string& yaml_text,
                                             const std::string& source_name = "<string>");

/// Reads the file at `path` and parses it (`path` is the source name of messages).
/// kIoError when it cannot be opened or read; otherwise as parsePipelineOptions().
Result<PipelineOptions> loadPipelineOptions(const std::string& path);

/// Every key of `options` as YAML, under a comment header saying what the file is;
/// parsePipelineOptions() reads it back to equal options. Does not validate.
std::string toYaml(const PipelineOptions& options);

/// Writes toYaml(options) to `path` (replacing it). kIoError when the file cannot be
/// written. Does not validate (so that an invalid set can be saved and inspected).
Check savePipelineOptions(const PipelineOptions& options, const std::string& path);

}  // namespace kinojgm
