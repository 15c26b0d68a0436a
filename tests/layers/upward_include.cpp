// Probe of tests/layers_test.cmake: a source of the lowest layer (core) that includes a header of a
// higher layer (model: the model seam). It must NOT compile: the core layer's include path has only
// core's headers.
#include "issmpc/model.h"

int issmpc_layer_probe_upward() { return 0; }
