#include "sedmon/proxy_protocol.h"

#include <array>
#include <chrono>
#include <cstring>
#include <memory>
#include <utility>

namespace sed {
namespace asio = boost::asio;
using asio::ip::tcp;

namespace {

constexpr uint8_t kSignature[kProxyV2SignatureBytes] = {0x0D, 0x0A, 0x0D, 0x0A, 0x00, 0x0D,
                                                        0x0A, 0x51, 0x55, 0x49, 0x54, 0x0A};
// While the bytes so far are a proper prefix of the signature, look again this often (the header
// comes in one segment from HAProxy; this is the rare split case, not a busy loop).
constexpr int kPeekRetryMs = 2;

asio::ip::address Normalise(const asio::ip::address& a) {
  if (a.is_v6() && a.to_v6().is_v4_mapped()) {
    return asio::ip::make_address_v4(asio::ip::v4_mapped, a.to_v6());
  }
  return a;
}

uint16_t Be16(const uint8_t* p) { return static_cast<uint16_t>((p[0] << 8) | p[1]); }

}  // namespace

StatusOr<std::vector<AddressRange>> ParseAddressRanges(const std::string& text) {
  std::vector<AddressRange> ranges;
  size_t start = 0;
  while (start <= text.size()) {
    size_t comma = text.find(',', start);
    if (comma == std::string::npos) comma = text.size();
    std::string entry = text.substr(start, comma - start);
    while (!entry.empty() && entry.front() == ' ') entry.erase(entry.begin());
    while (!entry.empty() && entry.back() == ' ') entry.pop_back();
    start = comma + 1;
    if (entry.empty()) {
      return Status::InvalidArgument(
          "address range list '" + text +
          "': an empty entry (expected address/bits, e.g. 127.0.0.1/32)");
    }
    const size_t slash = entry.find('/');
    const std::string addr_text = entry.substr(0, slash);
    boost::system::error_code ec;
    AddressRange r;
    r.network = asio::ip::make_address(addr_text, ec);
    if (ec) {
      return Status::InvalidArgument("address range '" + entry + "': '" + addr_text +
                                     "' is not an IPv4 or IPv6 address");
    }
    r.network = Normalise(r.network);
    const int max_bits = r.network.is_v4() ? 32 : 128;
    r.prefix_bits = max_bits;
    if (slash != std::string::npos) {
      const std::string bits = entry.substr(slash + 1);
      char* end = nullptr;
      const long n = bits.empty() ? -1 : std::strtol(bits.c_str(), &end, 10);
      if (bits.empty() || *end != '\0' || n < 0 || n > max_bits) {
        return Status::InvalidArgument("address range '" + entry + "': the prefix length '" + bits +
                                       "' is not a number from 0 to " + std::to_string(max_bits));
      }
      r.prefix_bits = static_cast<int>(n);
    }
    ranges.push_back(r);
  }
  return ranges;
}

bool InRanges(const std::vector<AddressRange>& ranges, const asio::ip::address& address) {
  const asio::ip::address a = Normalise(address);
  for (const AddressRange& r : ranges) {
    if (a.is_v4() != r.network.is_v4()) continue;
    std::array<uint8_t, 16> x{}, y{};
    size_t n = 4;
    if (a.is_v4()) {
      const auto ab = a.to_v4().to_bytes(), rb = r.network.to_v4().to_bytes();
      std::copy(ab.begin(), ab.end(), x.begin());
      std::copy(rb.begin(), rb.end(), y.begin());
    } else {
      n = 16;
      const auto ab = a.to_v6().to_bytes(), rb = r.network.to_v6().to_bytes();
      std::copy(ab.begin(), ab.end(), x.begin());
      std::copy(rb.begin(), rb.end(), y.begin());
    }
    bool match = true;
    for (size_t i = 0; i < n && match; ++i) {
      const int bits = std::min(8, std::max(0, r.prefix_bits - static_cast<int>(8 * i)));
      const uint8_t mask = static_cast<uint8_t>(bits == 0 ? 0 : 0xFF << (8 - bits));
      match = (x[i] & mask) == (y[i] & mask);
    }
    if (match) return true;
  }
  return false;
}

std::string FormatAddressRanges(const std::vector<AddressRange>& ranges) {
  std::string out;
  for (const AddressRange& r : ranges) {
    if (!out.empty()) out += ",";
    out += r.network.to_string() + "/" + std::to_string(r.prefix_bits);
  }
  return out;
}

ProxyPrefix ClassifyProxyPrefix(const uint8_t* data, size_t size) {
  const size_t n = std::min(size, kProxyV2SignatureBytes);
  if (std::memcmp(data, kSignature, n) != 0) return ProxyPrefix::kNotProxy;
  return n == kProxyV2SignatureBytes ? ProxyPrefix::kProxy : ProxyPrefix::kNeedMore;
}

StatusOr<size_t> ProxyV2HeaderSize(const uint8_t* fixed) {
  const int version = fixed[12] >> 4, command = fixed[12] & 0x0F;
  if (version != 2) {
    return Status::InvalidArgument("PROXY header byte 13: version " + std::to_string(version) +
                                   " (expected 2)");
  }
  if (command > 1) {
    return Status::InvalidArgument("PROXY header byte 13: command " + std::to_string(command) +
                                   " (expected 0 LOCAL or 1 PROXY)");
  }
  const size_t size = kProxyV2FixedBytes + Be16(fixed + 14);
  if (size > kProxyV2MaxHeaderBytes) {
    return Status::InvalidArgument("PROXY header bytes 15-16: " + std::to_string(size) +
                                   " bytes in all, more than the " +
                                   std::to_string(kProxyV2MaxHeaderBytes) + " taken");
  }
  return size;
}

Status ParseProxyV2(const uint8_t* data, size_t size, ProxyHeader* header) {
  *header = ProxyHeader();
  if (size < kProxyV2FixedBytes || ClassifyProxyPrefix(data, size) != ProxyPrefix::kProxy) {
    return Status::InvalidArgument("not a PROXY v2 header (signature)");
  }
  StatusOr<size_t> whole = ProxyV2HeaderSize(data);
  if (!whole.ok()) return whole.status();
  if (*whole != size) {
    return Status::InvalidArgument("PROXY header: " + std::to_string(size) + " bytes given, its " +
                                   "length field says " + std::to_string(*whole));
  }
  const bool local = (data[12] & 0x0F) == 0;
  const int family = data[13] >> 4, transport = data[13] & 0x0F;
  const size_t block = size - kProxyV2FixedBytes;
  const uint8_t* a = data + kProxyV2FixedBytes;
  // LOCAL: the receiver "must use the real connection endpoints and discard the protocol block";
  // likewise an UNSPEC or UNIX family.
  if (local || family == 0 || family == 3) return Status::Ok();
  if (family != 1 && family != 2) {
    return Status::InvalidArgument("PROXY header byte 14: address family " +
                                   std::to_string(family) + " (expected 0-3)");
  }
  if (transport != 1) {
    return Status::InvalidArgument("PROXY header byte 14: transport " + std::to_string(transport) +
                                   " (expected 1, STREAM: the daemon serves TCP)");
  }
  const size_t need = family == 1 ? 12 : 36;
  if (block < need) {
    return Status::InvalidArgument("PROXY header: " + std::to_string(block) +
                                   " bytes of addresses, fewer than the " + std::to_string(need) +
                                   " of " + (family == 1 ? "IPv4" : "IPv6"));
  }
  if (family == 1) {
    asio::ip::address_v4::bytes_type s, d;
    std::memcpy(s.data(), a, 4);
    std::memcpy(d.data(), a + 4, 4);
    header->source = asio::ip::address_v4(s);
    header->destination = asio::ip::address_v4(d);
    header->source_port = Be16(a + 8);
    header->destination_port = Be16(a + 10);
  } else {
    asio::ip::address_v6::bytes_type s, d;
    std::memcpy(s.data(), a, 16);
    std::memcpy(d.data(), a + 16, 16);
    header->source = Normalise(asio::ip::address_v6(s));
    header->destination = Normalise(asio::ip::address_v6(d));
    header->source_port = Be16(a + 32);
    header->destination_port = Be16(a + 34);
  }
  header->has_source = true;
  return Status::Ok();
}

namespace {

// One preamble read: owns the socket until done; every handler runs on the socket's strand.
class PreambleOp : public std::enable_shared_from_this<PreambleOp> {
 public:
  PreambleOp(tcp::socket socket, ProxyPreambleDone done)
      : socket_(std::move(socket)),
        deadline_(socket_.get_executor()),
        retry_(socket_.get_executor()),
        done_(std::move(done)) {}

  tcp::socket::executor_type executor() { return socket_.get_executor(); }

  void Start(int timeout_ms) {
    deadline_.expires_after(std::chrono::milliseconds(timeout_ms));
    deadline_.async_wait([self = shared_from_this(), timeout_ms](boost::system::error_code ec) {
      if (ec || self->finished_) return;
      self->Finish(Status::IoError("no PROXY header nor first frame within " +
                                   std::to_string(timeout_ms) + " ms"),
                   std::nullopt);
    });
    WaitReadable();
  }

 private:
  void WaitReadable() {
    socket_.async_wait(
        tcp::socket::wait_read, [self = shared_from_this()](boost::system::error_code ec) {
          if (self->finished_) return;
          if (ec) {
            self->Finish(Status::IoError("before the PROXY header: " + ec.message()), std::nullopt);
            return;
          }
          self->Peek();
        });
  }

  void Peek() {
    boost::system::error_code ec;
    const size_t n = socket_.receive(asio::buffer(buf_.data(), kProxyV2FixedBytes),
                                     tcp::socket::message_peek, ec);
    if (ec == asio::error::would_block || ec == asio::error::try_again) {
      WaitReadable();
      return;
    }
    if (ec || n == 0) {
      Finish(Status::IoError(ec ? "before the PROXY header: " + ec.message()
                                : "the peer closed before sending anything"),
             std::nullopt);
      return;
    }
    const ProxyPrefix p = ClassifyProxyPrefix(buf_.data(), n);
    if (p == ProxyPrefix::kNotProxy) {
      Finish(Status::Ok(), std::nullopt);  // an ordinary client: nothing consumed
      return;
    }
    if (p == ProxyPrefix::kNeedMore || n < kProxyV2FixedBytes) {
      retry_.expires_after(std::chrono::milliseconds(kPeekRetryMs));
      retry_.async_wait([self = shared_from_this()](boost::system::error_code e) {
        if (!e && !self->finished_) self->Peek();
      });
      return;
    }
    StatusOr<size_t> size = ProxyV2HeaderSize(buf_.data());
    if (!size.ok()) {
      Finish(size.status(), std::nullopt);
      return;
    }
    // The header is ours to consume whole; what follows it stays in the socket.
    asio::async_read(
        socket_, asio::buffer(buf_.data(), *size),
        [self = shared_from_this(), size = *size](boost::system::error_code e, size_t) {
          if (self->finished_) return;
          if (e) {
            self->Finish(Status::IoError("inside the PROXY header: " + e.message()), std::nullopt);
            return;
          }
          ProxyHeader header;
          Status s = ParseProxyV2(self->buf_.data(), size, &header);
          self->Finish(s, s.ok() ? std::optional<ProxyHeader>(header) : std::nullopt);
        });
  }

  void Finish(Status status, std::optional<ProxyHeader> header) {
    finished_ = true;
    deadline_.cancel();
    retry_.cancel();
    // A pending wait or read on the socket ends with operation_aborted and sees finished_.
    boost::system::error_code ignored;
    if (!status.ok()) socket_.cancel(ignored);
    ProxyPreambleDone done = std::move(done_);
    done(std::move(status), std::move(socket_), std::move(header));
  }

  tcp::socket socket_;
  asio::steady_timer deadline_, retry_;
  ProxyPreambleDone done_;
  std::array<uint8_t, kProxyV2MaxHeaderBytes> buf_{};
  bool finished_ = false;
};

}  // namespace

void ReadProxyPreamble(tcp::socket socket, int timeout_ms, ProxyPreambleDone done) {
  auto op = std::make_shared<PreambleOp>(std::move(socket), std::move(done));
  asio::dispatch(op->executor(), [op, timeout_ms] { op->Start(timeout_ms); });
}

}  // namespace sed
