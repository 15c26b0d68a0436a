// libFuzzer target: the model-file loader (JSON text → LstmModelFile, lstm_io.h). See fuzz_inputs.h.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "fuzz_inputs.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  issmpc::fuzz::FeedModelFile(std::string_view(reinterpret_cast<const char*>(data), size));
  return 0;
}
