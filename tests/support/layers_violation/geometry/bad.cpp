// A geometry file that includes a layer above it (scripts/check_layers.sh must refuse it).
#include "viz/renderer.h"
