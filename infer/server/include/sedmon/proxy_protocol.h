#pragma once
// PROXY protocol version 2 (HAProxy's "send-proxy-v2"; the spec is haproxy's
// doc/proxy-protocol.txt): a balancer in TCP mode prefixes each connection with a binary header
// naming the client's real address, so that the daemon's per-address limits, logs and observers
// see the robot rather than the balancer.
//   ParseAddressRanges / InRanges: the --proxy-protocol-from list ("127.0.0.1/32,10.0.0.0/8").
//   ClassifyProxyPrefix / ProxyV2HeaderSize / ParseProxyV2: pure functions over bytes (fuzzed).
//   ReadProxyPreamble: the asynchronous step that takes the header off an accepted socket.
// No valid sedmon frame starts with the 12-byte signature (its 5th byte would be protobuf tag 0),
// so a header is told from a robot's first frame by its bytes alone: from a listed balancer the
// header is optional (a direct connection from the same host works), from any other address it is
// refused (Connection, infer/server/include/sedmon/connection.h).
// Version 1 (the text "PROXY TCP4 ...") is not accepted.
// Thread-safety: the pure functions are; ReadProxyPreamble runs on the socket's executor.

#include <boost/asio.hpp>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "sedmon/status.h"

namespace sed {

// The 12-byte signature, the 16-byte fixed part (signature, version/command, family, length), and
// the largest header taken: HAProxy's addresses and TLVs are far below it.
constexpr size_t kProxyV2SignatureBytes = 12;
constexpr size_t kProxyV2FixedBytes = 16;
constexpr size_t kProxyV2MaxHeaderBytes = 1024;
// A listed balancer must have sent the header (or a first byte that is not one) by then.
constexpr int kProxyHeaderTimeoutMs = 5000;

struct AddressRange {
  boost::asio::ip::address network;
  int prefix_bits = 0;
};
// "a.b.c.d/n" or "v6/n" entries separated by commas; a bare address is /32 or /128. An error names
// the entry and what was expected.
StatusOr<std::vector<AddressRange>> ParseAddressRanges(const std::string& text);
// IPv4-mapped IPv6 addresses (a dual-stack listener's view of IPv4 peers) match IPv4 ranges.
bool InRanges(const std::vector<AddressRange>& ranges, const boost::asio::ip::address& address);
std::string FormatAddressRanges(const std::vector<AddressRange>& ranges);

enum class ProxyPrefix {
  kNotProxy,  // the first bytes differ from the signature: an ordinary client
  kNeedMore,  // all bytes so far match a proper prefix of the signature
  kProxy,     // the signature is complete
};
ProxyPrefix ClassifyProxyPrefix(const uint8_t* data, size_t size);

// Given the 16 fixed bytes of a header whose signature matched: the size of the whole header, or
// InvalidArgument naming the bad version, command or length.
StatusOr<size_t> ProxyV2HeaderSize(const uint8_t* fixed);

struct ProxyHeader {
  // LOCAL (a balancer's own connection, e.g. a health check), or PROXY over an unspecified or
  // UNIX family: no client address; the connection's own endpoints stand.
  bool has_source = false;
  boost::asio::ip::address source, destination;
  uint16_t source_port = 0, destination_port = 0;
};
// Parses a whole header (size = ProxyV2HeaderSize). TLVs are skipped. An error names the field.
Status ParseProxyV2(const uint8_t* data, size_t size, ProxyHeader* header);

// Takes a PROXY v2 header off `socket` if one comes first, consuming exactly its bytes: the first
// bytes are peeked, so an ordinary client's bytes (TLS records included) stay in the socket for the
// connection. `done` runs on the socket's executor with the socket and the header (nullopt: the
// client sent none); an error when the header is malformed, the peer closed first, or nothing
// decisive arrived within timeout_ms.
using ProxyPreambleDone = std::function<void(Status status, boost::asio::ip::tcp::socket socket,
                                             std::optional<ProxyHeader> header)>;
void ReadProxyPreamble(boost::asio::ip::tcp::socket socket, int timeout_ms, ProxyPreambleDone done);

}  // namespace sed
