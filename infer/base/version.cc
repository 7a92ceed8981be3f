#include "sedmon/version.h"

namespace sed {
const char* Version() { return SED_VERSION_STRING; }
}  // namespace sed
