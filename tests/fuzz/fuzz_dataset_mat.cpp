// libFuzzer target: the .mat loaders (LoadDataset, dataset_io.cpp; ReadSignal, signal_io.cpp). They read
// files, so each input is written to a file of this process first. See fuzz_inputs.h.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "fuzz_inputs.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const issmpc::fuzz::ScratchFile file("input.mat");
  issmpc::fuzz::FeedDataFile(std::string_view(reinterpret_cast<const char*>(data), size), file.path());
  return 0;
}
