#include "sedmon/tls_context.h"

#include <sys/stat.h>

#include <cerrno>
#include <cstring>
#include <fstream>

namespace sed {
namespace {

namespace ssl = boost::asio::ssl;

// A file that cannot be opened is named with errno's reason, which OpenSSL's PEM errors hide.
Status CheckReadable(const char* flag, const std::string& path) {
  std::ifstream f(path);
  if (!f)
    return Status::InvalidArgument(std::string(flag) + " " + path + ": " + std::strerror(errno));
  return Status::Ok();
}

Status Failed(const char* flag, const std::string& path, const boost::system::error_code& ec) {
  return Status::InvalidArgument(std::string(flag) + " " + path + ": " + ec.message());
}

}  // namespace

StatusOr<std::shared_ptr<ssl::context>> MakeServerTlsContext(const TlsServerFiles& files,
                                                             std::string* warning) {
  if (files.cert.empty() || files.key.empty()) {
    return Status::InvalidArgument("--tls-cert and --tls-key go together: give both or neither");
  }
  SED_RETURN_IF_ERROR(CheckReadable("--tls-cert", files.cert));
  SED_RETURN_IF_ERROR(CheckReadable("--tls-key", files.key));
  if (!files.client_ca.empty())
    SED_RETURN_IF_ERROR(CheckReadable("--tls-client-ca", files.client_ca));
  auto context = std::make_shared<ssl::context>(ssl::context::tls_server);
  boost::system::error_code ec;
  context->set_options(ssl::context::default_workarounds | ssl::context::no_sslv2 |
                           ssl::context::no_sslv3 | ssl::context::no_tlsv1 |
                           ssl::context::no_tlsv1_1 | ssl::context::single_dh_use,
                       ec);
  if (ec) return Status::Internal("TLS options: " + ec.message());
  if (SSL_CTX_set_min_proto_version(context->native_handle(), TLS1_2_VERSION) != 1) {
    return Status::Internal("TLS: cannot require TLS 1.2 or newer");
  }
  context->use_certificate_chain_file(files.cert, ec);
  if (ec) return Failed("--tls-cert", files.cert, ec);
  context->use_private_key_file(files.key, ssl::context::pem, ec);
  // OpenSSL checks the key against the certificate as it loads it ("key values mismatch").
  if (ec && ec.message().find("mismatch") == std::string::npos) {
    return Failed("--tls-key", files.key, ec);
  }
  if (ec || SSL_CTX_check_private_key(context->native_handle()) != 1) {
    return Status::InvalidArgument("--tls-key " + files.key +
                                   ": the key does not match the certificate of --tls-cert " +
                                   files.cert);
  }
  struct stat st;
  if (warning && ::stat(files.key.c_str(), &st) == 0 && (st.st_mode & S_IROTH)) {
    *warning = "--tls-key " + files.key + " is readable by every user: chmod o-r " + files.key;
  }
  if (!files.client_ca.empty()) {
    context->load_verify_file(files.client_ca, ec);
    if (ec) return Failed("--tls-client-ca", files.client_ca, ec);
    // The CA names sent in the CertificateRequest, so a client can pick its certificate.
    if (STACK_OF(X509_NAME)* names = SSL_load_client_CA_file(files.client_ca.c_str())) {
      SSL_CTX_set_client_CA_list(context->native_handle(), names);
    }
    context->set_verify_mode(ssl::verify_peer | ssl::verify_fail_if_no_peer_cert, ec);
    if (ec) return Failed("--tls-client-ca", files.client_ca, ec);
  }
  return context;
}

}  // namespace sed
