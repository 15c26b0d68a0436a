#pragma once
// The Python Model's C++ side, shared by the bindings that take a model (control).
#include <utility>

#include "issmpc/model_file.h"

namespace issmpc_python {

struct PyModel {
  explicit PyModel(issmpc::ModelFile f) : file(std::move(f)) {}
  issmpc::ModelFile file;
};

}  // namespace issmpc_python
