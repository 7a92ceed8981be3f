#include "sedmon/client.h"

#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>

#include <algorithm>
#include <boost/asio/ssl.hpp>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace sed {

namespace asio = boost::asio;
namespace ssl = asio::ssl;
using asio::ip::tcp;

struct Client::Tls {
  Tls() : context(ssl::context::tls_client) {}
  ssl::context context;
  std::unique_ptr<ssl::stream<tcp::socket&>> stream;  // made once the context is set up
};

Status ParseHostPort(const std::string& text, std::string* host, uint16_t* port) {
  std::string h, p;
  if (!text.empty() && text[0] == '[') {
    const size_t close = text.find(']');
    if (close == std::string::npos || close + 1 >= text.size() || text[close + 1] != ':') {
      return Status::InvalidArgument("'" + text + "': expected [v6-address]:port");
    }
    h = text.substr(1, close - 1);
    p = text.substr(close + 2);
  } else {
    const size_t colon = text.rfind(':');
    if (colon == std::string::npos || colon == 0) {
      return Status::InvalidArgument("'" + text + "': expected host:port, e.g. 127.0.0.1:7450");
    }
    h = text.substr(0, colon);
    p = text.substr(colon + 1);
  }
  if (p.empty() || p.size() > 5 || p.find_first_not_of("0123456789") != std::string::npos ||
      std::stoul(p) > 65535) {
    return Status::InvalidArgument("'" + text + "': port '" + p +
                                   "' is not a number from 0 to 65535");
  }
  *host = h;
  *port = static_cast<uint16_t>(std::stoul(p));
  return Status::Ok();
}

v1::Hello MakeHello(const std::string& robot_id, const std::string& session_id) {
  v1::Hello hello;
  hello.set_protocol_version(1);
  hello.set_robot_id(robot_id);
  hello.set_session_id(session_id);
  return hello;
}

v1::Sample* AddSample(v1::Samples* samples, v1::Stream stream, double t,
                      const std::vector<double>& values) {
  v1::Sample* s = samples->add_samples();
  s->set_stream(stream);
  s->set_t(t);
  for (size_t i = 0; i < values.size(); ++i) {
    const bool missing = std::isnan(values[i]);
    if (missing && i < 64) s->set_missing_mask(s->missing_mask() | (uint64_t{1} << i));
    s->add_values(missing ? 0.0f : static_cast<float>(values[i]));
  }
  return s;
}

Client::Client(ClientOptions options) : options_(std::move(options)), socket_(io_) {}
Client::~Client() { Close(); }

bool Client::RunWithDeadline(Clock::time_point deadline, OnTimeout on_timeout) {
  io_.restart();
  const auto now = Clock::now();
  if (now < deadline) {
    io_.run_for(deadline - now);
  } else {
    io_.poll();
  }
  // The io_context stops by itself when its last operation has completed.
  if (io_.stopped()) return true;
  boost::system::error_code ignored;
  if (on_timeout == OnTimeout::kClose) {
    socket_.close(ignored);
  } else {
    socket_.cancel(ignored);
  }
  io_.restart();
  io_.run();  // completes the operation, with its result or operation_aborted
  return false;
}

Status Client::Connect(const std::string& host, uint16_t port, int timeout_ms) {
  Close();
  tls_.reset();
  eof_ = false;
  in_ = FrameReader();
  const std::string where = host + ":" + std::to_string(port);
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  boost::system::error_code ec;
  tcp::resolver resolver(io_);
  const auto endpoints = resolver.resolve(host, std::to_string(port), ec);
  if (ec) return Status::NotFound("cannot resolve " + host + ": " + ec.message());
  boost::system::error_code result;
  asio::async_connect(
      socket_, endpoints,
      [&](const boost::system::error_code& e, const tcp::endpoint&) { result = e; });
  if (!RunWithDeadline(deadline, OnTimeout::kClose)) {
    return Status::IoError("connecting to " + where + ": timed out after " +
                           std::to_string(timeout_ms) + " ms");
  }
  if (result) {
    socket_.close(ec);
    return Status::IoError("connecting to " + where + ": " + result.message());
  }
  socket_.set_option(tcp::no_delay(true), ec);
  if (options_.ack_timeout_ms > 0) {
    const unsigned int ms = static_cast<unsigned int>(options_.ack_timeout_ms);
    if (::setsockopt(socket_.native_handle(), IPPROTO_TCP, TCP_USER_TIMEOUT, &ms, sizeof ms) != 0) {
      const int e = errno;
      socket_.close(ec);
      return Status::IoError("connecting to " + where + ": setsockopt TCP_USER_TIMEOUT " +
                             std::to_string(ms) + " ms: " + std::strerror(e));
    }
  }
  if (options_.tls_ca_file.empty()) return Status::Ok();
  return StartTls(host, port, timeout_ms);
}

Status Client::StartTls(const std::string& host, uint16_t port, int timeout_ms) {
  const std::string where = host + ":" + std::to_string(port);
  auto fail = [&](Status status) {
    boost::system::error_code ignored;
    socket_.close(ignored);
    return status;
  };
  auto tls = std::make_unique<Tls>();
  boost::system::error_code ec;
  tls->context.set_options(ssl::context::default_workarounds | ssl::context::no_sslv2 |
                               ssl::context::no_sslv3 | ssl::context::no_tlsv1 |
                               ssl::context::no_tlsv1_1,
                           ec);
  SSL_CTX_set_min_proto_version(tls->context.native_handle(), TLS1_2_VERSION);
  tls->context.load_verify_file(options_.tls_ca_file, ec);
  if (ec) {
    return fail(
        Status::InvalidArgument("TLS CA file " + options_.tls_ca_file + ": " + ec.message()));
  }
  if (!options_.tls_cert_file.empty()) {
    tls->context.use_certificate_chain_file(options_.tls_cert_file, ec);
    if (ec) {
      return fail(Status::InvalidArgument("TLS certificate " + options_.tls_cert_file + ": " +
                                          ec.message()));
    }
    tls->context.use_private_key_file(options_.tls_key_file, ssl::context::pem, ec);
    if (ec) {
      return fail(
          Status::InvalidArgument("TLS key " + options_.tls_key_file + ": " + ec.message()));
    }
  }
  tls->stream = std::make_unique<ssl::stream<tcp::socket&>>(socket_, tls->context);
  const std::string name = options_.tls_server_name.empty() ? host : options_.tls_server_name;
  tls->stream->set_verify_mode(ssl::verify_peer);
  // host_name_verification leaves OpenSSL's result unspecified when only the name is wrong:
  // remember it, to say so.
  auto wrong_name = std::make_shared<bool>(false);
  tls->stream->set_verify_callback([check = ssl::host_name_verification(name), wrong_name](
                                       bool preverified, ssl::verify_context& ctx) {
    const bool ok = check(preverified, ctx);
    if (preverified && !ok) *wrong_name = true;
    return ok;
  });
  boost::system::error_code not_ip;
  asio::ip::make_address(name, not_ip);
  if (not_ip) SSL_set_tlsext_host_name(tls->stream->native_handle(), name.c_str());  // SNI
  boost::system::error_code result;
  tls->stream->async_handshake(ssl::stream_base::client,
                               [&](const boost::system::error_code& e) { result = e; });
  if (!RunWithDeadline(Clock::now() + std::chrono::milliseconds(timeout_ms), OnTimeout::kClose)) {
    return fail(Status::IoError("TLS handshake with " + where + ": timed out after " +
                                std::to_string(timeout_ms) + " ms"));
  }
  if (result) {
    std::string why = result.message();
    const long verify = SSL_get_verify_result(tls->stream->native_handle());
    if (*wrong_name) {
      why += " (the certificate is not for " + name + ")";
    } else if (verify != X509_V_OK) {
      why += std::string(" (") + X509_verify_cert_error_string(verify) + ")";
    }
    return fail(Status::IoError("TLS handshake with " + where + ": " + why));
  }
  tls_ = std::move(tls);
  return Status::Ok();
}

size_t Client::ReadSome(uint8_t* data, size_t size, Clock::time_point deadline,
                        boost::system::error_code* ec) {
  size_t got = 0;
  auto done = [&](const boost::system::error_code& e, size_t n) {
    *ec = e;
    got = n;
  };
  // A TLS stream's buffered bytes are not visible to socket.available(): always read through it.
  if (tls_) {
    tls_->stream->async_read_some(asio::buffer(data, size), done);
  } else {
    socket_.async_read_some(asio::buffer(data, size), done);
  }
  RunWithDeadline(deadline, OnTimeout::kCancel);
  return got;
}

Status Client::Hello(const v1::Hello& hello, int timeout_ms, v1::Error::Code* refusal) {
  if (refusal != nullptr) *refusal = v1::Error::CODE_UNSPECIFIED;
  v1::ClientMessage m;
  *m.mutable_hello() = hello;
  if (hello.auth_token().empty()) m.mutable_hello()->set_auth_token(options_.auth_token);
  std::string frame;
  if (!AppendFrame(m, &frame)) return Status::OutOfRange("the hello exceeds the frame limit");
  SED_RETURN_IF_ERROR(SendBytes(frame));
  v1::ServerMessage reply;
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    const int left = static_cast<int>(
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count());
    SED_ASSIGN_OR_RETURN(
        const ReadResult r,
        ReadUntil(&reply, Clock::now() + std::chrono::milliseconds(left > 0 ? left : 0)));
    if (r == ReadResult::kTimeout) {
      return Status::IoError("no welcome within " + std::to_string(timeout_ms) + " ms");
    }
    if (r == ReadResult::kClosed) {
      return Status::IoError("the daemon closed the connection before its welcome");
    }
    if (reply.has_welcome()) {
      welcome_ = reply.welcome();
      absent_.clear();
      return Status::Ok();
    }
    if (reply.has_error() && reply.error().fatal()) {
      if (refusal != nullptr) *refusal = reply.error().code();
      return Status::FailedPrecondition(
          "daemon refused the session: " + v1::Error::Code_Name(reply.error().code()) + ": " +
          reply.error().message());
    }
    if (reply.has_goodbye()) {
      return Status::FailedPrecondition("daemon closed the session: " + reply.goodbye().reason());
    }
  }
}

Status FrameClientMessage(const v1::ClientMessage& message, std::string* frame) {
  if (!AppendFrame(message, frame)) {
    return Status::OutOfRange("message of " + std::to_string(message.ByteSizeLong()) +
                              " bytes exceeds the " + std::to_string(kMaxFrameBytes) +
                              "-byte frame limit: send fewer samples per message");
  }
  return Status::Ok();
}

Status Client::Send(const v1::ClientMessage& message) {
  std::string frame;
  SED_RETURN_IF_ERROR(FrameClientMessage(message, &frame));
  return SendBytes(frame);
}

Status Client::SendSamples(const v1::Samples& samples) {
  v1::ClientMessage m;
  *m.mutable_samples() = samples;
  return Send(m);
}

Status Client::SendEnd() {
  v1::ClientMessage m;
  m.mutable_end();
  return Send(m);
}

Status Client::SendBytes(const std::string& bytes) {
  boost::system::error_code ec;
  if (tls_) {
    asio::write(*tls_->stream, asio::buffer(bytes), ec);
  } else {
    asio::write(socket_, asio::buffer(bytes), ec);
  }
  if (ec) return Status::IoError("sending to the daemon: " + ec.message());
  return Status::Ok();
}

DecodeResult Client::TakeFrame(v1::ServerMessage* message, Status* error) {
  Frame frame;
  std::string why;
  const DecodeResult r = in_.Next(&frame, &why);
  if (r == DecodeResult::kBad)
    *error = Status::InvalidArgument("the daemon sent a bad frame: " + why);
  if (r != DecodeResult::kGood) return r;
  const bool parsed = message->ParseFromArray(frame.payload, static_cast<int>(frame.size));
  if (!parsed) {
    *error = Status::InvalidArgument("the daemon sent a frame that is not a sed.v1.ServerMessage");
    return DecodeResult::kBad;
  }
  return DecodeResult::kGood;
}

StatusOr<Client::ReadResult> Client::Read(v1::ServerMessage* message, int timeout_ms) {
  return ReadUntil(message, Clock::now() + std::chrono::milliseconds(timeout_ms));
}

StatusOr<Client::ReadResult> Client::ReadUntil(v1::ServerMessage* message,
                                               Clock::time_point deadline) {
  constexpr size_t kChunk = 64 * 1024;
  for (;;) {
    Status bad;
    const DecodeResult r = TakeFrame(message, &bad);
    if (r == DecodeResult::kGood) {
      if (message->has_notice()) NoteStream(message->notice());
      return ReadResult::kMessage;
    }
    if (r == DecodeResult::kBad) return bad;
    if (eof_ || !socket_.is_open()) {
      if (in_.buffered() > 0)
        return Status::IoError("the daemon closed the connection inside a frame");
      return ReadResult::kClosed;
    }
    boost::system::error_code ec;
    const size_t got = ReadSome(in_.Prepare(kChunk), kChunk, deadline, &ec);
    in_.Commit(ec ? 0 : got);
    if (!ec) continue;
    if (ec == asio::error::operation_aborted) return ReadResult::kTimeout;
    // The daemon ends TLS without close_notify: Goodbye, not close_notify, marks a whole session.
    if (ec == asio::error::eof || (tls_ && ec == ssl::error::stream_truncated)) {
      eof_ = true;
      continue;
    }
    return Status::IoError(std::string("reading from the daemon") + (tls_ ? " (TLS): " : ": ") +
                           ec.message());
  }
}

void Client::NoteStream(const v1::StreamNotice& notice) {
  const auto at = std::lower_bound(absent_.begin(), absent_.end(), notice.stream());
  const bool listed = at != absent_.end() && *at == notice.stream();
  if (notice.kind() == v1::StreamNotice::ABSENT && !listed) absent_.insert(at, notice.stream());
  if (notice.kind() == v1::StreamNotice::RESUMED && listed) absent_.erase(at);
}

std::string ProvenanceCsvFields(const v1::Decision& d) {
  std::string out;
  char field[32];
  for (int i = 0; i < 4; ++i) {
    // %.6g: what train_sed predict's ostream writes for the same float.
    if (i < d.coverage_size()) {
      std::snprintf(field, sizeof field, ",%.6g", static_cast<double>(d.coverage(i)));
      out += field;
    } else {
      out += ',';
    }
  }
  std::snprintf(field, sizeof field, ",%d,%u", d.partial() ? 1 : 0, d.late_samples());
  return out + field;
}

std::string DescribeNotice(const v1::StreamNotice& notice) {
  std::string name = v1::Stream_Name(notice.stream());
  if (name.rfind("STREAM_", 0) == 0) name = name.substr(7);
  for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (name.empty()) name = std::to_string(static_cast<int>(notice.stream()));
  const char* what = notice.kind() == v1::StreamNotice::ABSENT    ? "absent"
                     : notice.kind() == v1::StreamNotice::RESUMED ? "resumed"
                                                                  : "notice";
  return "stream " + name + " " + what + ": " + notice.message();
}

void Client::ShutdownSend() {
  boost::system::error_code ignored;
  socket_.shutdown(tcp::socket::shutdown_send, ignored);
}

void Client::Close() {
  boost::system::error_code ignored;
  if (socket_.is_open()) {
    socket_.shutdown(tcp::socket::shutdown_both, ignored);
    socket_.close(ignored);
  }
}

}  // namespace sed
