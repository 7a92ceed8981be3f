#pragma once
// The daemon's TLS configuration (--tls-cert, --tls-key, --tls-client-ca) as a Boost.Asio SSL
// context: TLS 1.2 or newer only, the server's certificate chain and key, and with a client CA the
// client's certificate required and verified against it (mutual TLS). docs/security.md.
// Thread-safety: a context is read by many connections at once (OpenSSL's SSL_CTX is, once set up).

#include <boost/asio/ssl.hpp>
#include <memory>
#include <string>

#include "sedmon/status.h"

namespace sed {

struct TlsServerFiles {
  std::string cert;       // PEM: the server's certificate, then any intermediates
  std::string key;        // PEM: its private key (unencrypted)
  std::string client_ca;  // PEM: CA(s) client certificates must chain to; empty: no client cert
  bool enabled() const { return !cert.empty() || !key.empty(); }
};

// An error names the flag, the file and OpenSSL's reason (unreadable, not PEM, key does not match
// the certificate). *warning is set (not an error) when the key file is readable by others.
StatusOr<std::shared_ptr<boost::asio::ssl::context>> MakeServerTlsContext(
    const TlsServerFiles& files, std::string* warning);

}  // namespace sed
