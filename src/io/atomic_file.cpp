#include "atomic_file.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <system_error>
#include <fstream>
#include <random>
#include <sstream>

namespace kinojgm {
namespace detail {

Check writeFileAtomically(const std::string& path, std::string_view content) {
  if (path.empty()) return Error(Status::kIoError, "cannot write a file with an empty path");
  // The temporary + rename below would replace a device node (/dev/null: that happened
  // once, as root), a FIFO, a socket or a symbolic link by a regular file: refuse.
  std::error_code ec;
  const std::filesystem::file_status st = std::filesystem::symlink_status(path, ec);
  if (!ec && std::filesystem::exists(st) && !std::filesystem::is_regular_file(st))
    return Error(Status::kIoError, "'" + path + "' exists and is not a regular file (" +
                                       (std::filesystem::is_symlink(st)     ? "a symbolic link"
                                        : std::filesystem::is_directory(st) ? "a directory"
                                                                            : "a device, FIFO or socket") +
                                       "); not replaced");
  // A random suffix keeps two writers of the same path from sharing a temporary file.
  std::random_device rd;
  const std::string tmp = path + ".tmp" + std::to_string(rd() % 1000000u);
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return Error(Status::kIoError, "cannot open '" + tmp + "' for writing: " + std::strerror(errno));
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.flush();
    if (!out) {
      std::remove(tmp.c_str());
      return Error(Status::kIoError, "cannot write '" + tmp + "' (disk full?)");
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string reason = std::strerror(errno);
    std::remove(tmp.c_str());
    return Error(Status::kIoError, "cannot rename '" + tmp + "' to '" + path + "': " + reason);
  }
  return ok();
}

Result<std::string> readWholeFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Error(Status::kIoError, "cannot open '" + path + "': " + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return Error(Status::kIoError, "cannot read '" + path + "'");
  return ss.str();
}

}  // namespace detail
}  // namespace kinojgm
