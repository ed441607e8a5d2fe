// libFuzzer target: the PipelineOptions YAML reader on arbitrary bytes. A parse must
// end in a Status with a message, or in options that pass validate() and survive a
// write / read round trip unchanged; any crash, sanitizer report, uncaught exception
// or time-out is a finding (scripts/fuzz).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "kinojgm/pipeline.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace kinojgm;
  const std::string text(reinterpret_cast<const char*>(data), size);
  const Result<PipelineOptions> r = parsePipelineOptions(text, "fuzz.yaml");
  if (!r) {
    if (r.message().rfind("fuzz.yaml", 0) != 0) std::abort();  // every message names its source
    return 0;
  }
  if (!r->validate()) std::abort();  // accepted options are valid
  const std::string yaml = toYaml(*r);
  const Result<PipelineOptions> back = parsePipelineOptions(yaml, "fuzz.yaml");
  if (!back || toYaml(*back) != yaml) std::abort();  // and round-trip
  return 0;
}
