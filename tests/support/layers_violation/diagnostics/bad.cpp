// A diagnostics file that includes libidm (refused).
#include "libidm/run.h"
