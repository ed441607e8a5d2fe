// libFuzzer target: the FLIGHT.json reader on arbitrary bytes. A parse must end in a
// Status or in a valid record; a record the reader accepted must be writable unless
// the writer names the problem, and what is written must read back and write again
// to the same text; anything else traps (scripts/fuzz).
#include <cstddef>
#include <cstdint>
#include <string>

#include "kinojgm/io/flight_json.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace kinojgm;
  const std::string text(reinterpret_cast<const char*>(data), size);
  FlightRecord r;
  if (!parseFlightJson(text, &r)) return 0;
  if (!r.validate()) __builtin_trap();
  const Result<std::string> once = flightJson(r);
  if (!once) {
    if (once.message().empty()) __builtin_trap();
    return 0;
  }
  FlightRecord back;
  if (!parseFlightJson(*once, &back)) __builtin_trap();
  const Result<std::string> twice = flightJson(back);
  if (!twice || *twice != *once) __builtin_trap();
  return 0;
}
