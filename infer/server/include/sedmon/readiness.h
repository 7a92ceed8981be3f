#pragma once
// How sed_daemon tells whoever started it that it serves, so that no launcher reads its log:
//   --ready-fd N: once listening, "READY=1\nPORT=<tcp>\nHTTP_PORT=<http, 0 without --http>\n" is
//   written to file descriptor N, which is then closed (a pipe from a test or a script).
//   systemd (Type=notify: NOTIFY_SOCKET is set): sd_notify READY=1 with a STATUS line once
//   listening, RELOADING=1 then READY=1 around a SIGHUP reload, STOPPING=1 at shutdown.
// Both may be used at once. Thread-safety: call from one thread at a time.

#include <cstdint>
#include <string>

#include "sedmon/status.h"

namespace sed {

// Whether fd is an open file descriptor a readiness line can be written to (checked at start-up).
Status CheckReadyFd(int fd);
// fd < 0: only systemd (when NOTIFY_SOCKET is set).
Status NotifyReady(int fd, uint16_t port, uint16_t http_port, const std::string& status);
void NotifyReloading();
void NotifyReloaded(const std::string& status);
void NotifyStopping();

}  // namespace sed
