#pragma once
// Writing a file so that it appears complete or not at all. Private to the library.

#include <string>
#include <string_view>

#include "kinojgm/core/result.hpp"

namespace kinojgm {
namespace detail {

/// Writes `content` to a temporary file next to `path`, then renames it to `path`
/// (atomic on POSIX file systems). On any failure the temporary file is removed,
/// `path` is left as it was, and kIoError names the path and the reason.
Check writeFileAtomically(const std::string& path, std::string_view content);

/// The whole content of the file at `path`, or kIoError naming it.
Result<std::string> readWholeFile(const std::string& path);

}  // namespace detail
}  // namespace kinojgm
