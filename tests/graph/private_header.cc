// Built only by the ctest graph.private_header_unreachable (tests/CMakeLists.txt): a program that
// links sed_server may use its public headers, but not "metrics_text.h", which lives in
// infer/server/ beside the sources, outside the include/ folder sed_server exports. The check
// expects this file to fail on that include; its control, with infer/server on its include path,
// must build, so a failure for any other reason fails the check.
#include "metrics_text.h"
#include "sedmon/server.h"

int main() { return 0; }
