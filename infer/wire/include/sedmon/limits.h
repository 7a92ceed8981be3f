#pragma once
// Every limit of the daemon and of the wire protocol, in one place (docs/daemon.md, "Limits"). The
// daemon reports the per-session ones to each client in Welcome.limits. Each has a test that
// crosses it (tests/infer/frame_codec_test.cc, session_test.cc, server_test.cc). Thread-safety:
// constants only.

#include <cstddef>
#include <cstdint>

namespace sed {

// Largest payload of one frame (the varint32 length prefix excluded), both directions. A longer
// length prefix is a fatal BAD_FRAME: the stream cannot be resynchronised without reading it.
constexpr uint32_t kMaxFrameBytes = 1u << 20;  // 1 MiB
// A varint32 takes at most 5 bytes.
constexpr size_t kMaxFrameHeaderBytes = 5;

// Concurrent sessions (connections) a daemon serves; --max-sessions overrides. The next connection
// gets a fatal RESOURCE_EXHAUSTED error and is closed.
constexpr int kDefaultMaxSessions = 4096;

// Concurrent sessions from one peer IP address (any port); --max-sessions-per-peer overrides. The
// next one gets a fatal RESOURCE_EXHAUSTED error and is closed, like --max-sessions, so that one
// host (a buggy robot reconnecting in a loop, or an uninvited client) cannot take every session.
// A fleet behind one NAT address needs a larger value.
constexpr int kDefaultMaxSessionsPerPeer = 64;

// A TLS connection must finish its handshake within this long, or it is closed (logged as
// event=tls_handshake_failed); it holds a session slot meanwhile, so this bounds how long a peer
// that opens connections and says nothing can hold them before the idle timeout applies.
constexpr int kTlsHandshakeTimeoutMs = 10'000;

// Largest --auth-token-file accepted (a token is a line of text, typically 32-64 characters).
constexpr size_t kMaxAuthTokenBytes = 4096;

// A session that sends nothing for this long gets a fatal RESOURCE_EXHAUSTED error and is closed;
// --idle-timeout-s overrides.
constexpr int kDefaultIdleTimeoutMs = 30'000;

// A frame whose first byte has arrived must be whole within this long, or the connection gets a
// fatal RESOURCE_EXHAUSTED error and is drained; --frame-timeout-s overrides. Every byte received
// restarts the idle timeout, so without this a client trickling a byte a second (slow-loris) would
// hold its session slot, its read buffer and a --max-sessions-per-peer slot for ever while never
// sending a whole message. A robot's frame (one message per 100 ms, a few KiB) arrives in one or
// two reads; 10 s still lets a 1 MiB frame through a 100 KB/s link.
constexpr int kDefaultFrameTimeoutMs = 10'000;

// Outgoing messages queued per connection (one write in flight, the rest queued). When the queue
// holds this many, the daemon stops reading that connection (backpressure) until it drains to half.
constexpr size_t kMaxQueuedMessages = 256;
// A connection whose reading stays paused this long (a client that does not read its decisions) is
// closed with a fatal RESOURCE_EXHAUSTED error (sent best effort).
constexpr int kSlowReaderTimeoutMs = 10'000;

// Samples per second of the session's own clock (robot time), checked per 500 ms block: at most
// kMaxSamplesPerSecond / 2 samples land in one block; the rest are dropped with a non-fatal
// RESOURCE_EXHAUSTED error. Real rates are about 150 per second (OpenFace 30 Hz, openSMILE 100 Hz,
// robot topics 10 Hz, dialog events).
constexpr uint32_t kMaxSamplesPerSecond = 2000;

// How long a block stays open for late streams (Hello.lateness_s, --lateness-s). The default covers
// OpenFace's usual 100-300 ms behind the microphone; the bound keeps the open blocks of a session
// (and the delay of its decisions) bounded. A sample later than the lateness is dropped and
// counted (Goodbye.samples_late), with no error message and never closing the session.
constexpr double kDefaultLatenessSeconds = 0.5;
constexpr double kMaxLatenessSeconds = 5.0;
// At most one log line per session per this long about its late samples.
constexpr int kLateLogIntervalMs = 10'000;

// How many seconds of robot time a stream the model reads may go without a sample before the
// daemon sends a StreamNotice naming it (--stream-grace-s; 0: no notices). Five seconds is ten
// blocks: far above the gaps of a live tool (OpenFace at 30 Hz, openSMILE at 100 Hz, the robot at
// 10 Hz, a lateness of at most kMaxLatenessSeconds), and less than a tau of the paper's windows
// (5-10 s), so a window made without the stream is announced before or as its first decision
// comes, not minutes later.
constexpr double kDefaultStreamGraceSeconds = 5.0;
constexpr double kMaxStreamGraceSeconds = 3600.0;
// Under the utterance-duration DIALOG definition a dialog sample exists only inside an utterance:
// a pause in the conversation is no sample by design, so DIALOG gets at least this grace.
constexpr double kSparseDialogGraceSeconds = 30.0;

// Non-fatal errors a session may cause before it is closed (a client stuck in a loop of bad samples
// would otherwise make the daemon write an error per sample forever).
constexpr uint32_t kMaxErrorsPerSession = 1000;

// After a failed accept (EMFILE, ENFILE, ENOBUFS: out of descriptors or memory), how long the
// daemon waits before accepting again. The waiting connection stays in the backlog, so retrying at
// once would fail at once: a busy loop and a flood of accept_failed log lines.
constexpr int kAcceptRetryMs = 100;

// On SIGTERM/SIGINT, how long the daemon waits for the last decisions and Goodbyes to be written.
constexpr int kShutdownGraceMs = 2'000;

}  // namespace sed
