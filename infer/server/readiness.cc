#include "sedmon/readiness.h"

#include <fcntl.h>
#include <systemd/sd-daemon.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace sed {

Status CheckReadyFd(int fd) {
  if (fd < 0) return Status::Ok();
  const int flags = ::fcntl(fd, F_GETFL);
  if (flags < 0) {
    return Status::InvalidArgument("--ready-fd " + std::to_string(fd) +
                                   ": not an open file descriptor (" + std::strerror(errno) + ")");
  }
  if ((flags & O_ACCMODE) == O_RDONLY) {
    return Status::InvalidArgument("--ready-fd " + std::to_string(fd) + ": opened read-only");
  }
  // Not passed on to anything the daemon might start.
  ::fcntl(fd, F_SETFD, FD_CLOEXEC);
  return Status::Ok();
}

Status NotifyReady(int fd, uint16_t port, uint16_t http_port, const std::string& status) {
  sd_notifyf(0, "READY=1\nSTATUS=%s\nMAINPID=%lu", status.c_str(),
             static_cast<unsigned long>(::getpid()));
  if (fd < 0) return Status::Ok();
  const std::string line =
      "READY=1\nPORT=" + std::to_string(port) + "\nHTTP_PORT=" + std::to_string(http_port) + "\n";
  size_t done = 0;
  while (done < line.size()) {
    const ssize_t n = ::write(fd, line.data() + done, line.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string e = std::strerror(errno);
      ::close(fd);
      return Status::IoError("--ready-fd " + std::to_string(fd) + ": " + e);
    }
    done += static_cast<size_t>(n);
  }
  ::close(fd);
  return Status::Ok();
}

void NotifyReloading() { sd_notify(0, "RELOADING=1"); }

void NotifyReloaded(const std::string& status) {
  sd_notifyf(0, "READY=1\nSTATUS=%s", status.c_str());
}

void NotifyStopping() { sd_notify(0, "STOPPING=1"); }

}  // namespace sed
