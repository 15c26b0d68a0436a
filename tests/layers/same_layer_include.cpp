// Control probe of tests/layers_test.cmake: the same kind of source, including a header of its own
// layer (core) and of none above. It must compile, so the upward probe fails for the right reason.
#include "issmpc/options.h"

int issmpc_layer_probe_same() { return 0; }
