"""sedmon.Client: one session with sed_daemon (proto/sed.proto, docs/daemon.md) over TCP or TLS, with an
opt-in reconnect policy. Not thread-safe: one thread at a time per Client.

Reconnecting (reconnect=ReconnectPolicy(max_attempts=N, ...)): a connection lost after the Welcome (end of
stream without a Goodbye, a reset, a broken pipe, or the daemon shutting down: Error SHUTTING_DOWN) is
replaced by a new connection and a new session with the same Hello, the attempts spaced by Backoff. The
caller learns it from one Gap item out of read()/messages()/decisions() and from client.last_gap.

Without replay (the default) nothing is replayed or invented: samples given while disconnected are dropped
and counted (Gap.samples_dropped), and the new session's first decision comes a full window (tau +
lateness) of samples later. With replay=True the client keeps the samples of the next decision's window
(sedmon.ReplayBuffer, as the C++ ReconnectingClient::Replay::kWindow and sed_stream do) and those given while
disconnected, sends them to the new session first, and skips the decisions it makes again
(client.decisions_repeated): the decisions read equal an uninterrupted session's, each once; only samples
over the buffer's bound are dropped (Gap.samples_dropped). Never
retried: the first connect and hello, a fatal Error other than SHUTTING_DOWN, a Goodbye after end() or a
fatal error, a bad frame. Attempts are made by read() (which waits for those due within its timeout) and
send_samples() (which never waits). Once max_attempts have failed, every call raises ConnectionError
naming them; a reconnect refused for good (e.g. UNAUTHENTICATED) raises ProtocolError.

Heartbeats (heartbeat=True, the default): when the daemon takes them (Welcome.takes_heartbeat) and nothing
was sent for a third of its idle timeout (Welcome.limits.idle_timeout_ms), read() sends one, so that a robot
whose tools all pause keeps its session while it waits for decisions. client.heartbeat() sends one now.
"""

import socket
import ssl
import time
from typing import Dict, Iterable, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

from . import sed_pb2
from .framing import BAD, GOOD, decode_frame, encode_frame
from .replay import ReplayBuffer
from .values import Backoff, Decision, Gap, ReconnectPolicy, Sample, samples_message

# Default Client.connect(ack_timeout=): a live daemon's host acknowledges within milliseconds, even when
# the daemon is busy or paused; 10 s of silence is a dead link, not a slow one.
ACK_TIMEOUT = 10.0

# A heartbeat is due when nothing was sent for this share of the daemon's idle timeout (sed_stream's
# kHeartbeatsPerIdleTimeout): two may be lost before the daemon gives the session up.
HEARTBEATS_PER_IDLE_TIMEOUT = 3

# Samples per message when the replay buffer is sent again (the C++ client's kResendSamplesPerMessage).
_RESEND_SAMPLES_PER_MESSAGE = 1000

# Refusals of a hello that a moment may mend: a daemon stopping, a daemon full.
_TRANSIENT = (sed_pb2.Error.SHUTTING_DOWN, sed_pb2.Error.RESOURCE_EXHAUSTED)


class ProtocolError(Exception):
    """The daemon refused the session or sent something that is not a frame. code: the Error code, if any."""

    def __init__(self, message: str, code: int = sed_pb2.Error.CODE_UNSPECIFIED):
        super().__init__(message)
        self.code = code


def tls_context(ca_file: str, cert_file: Optional[str] = None, key_file: Optional[str] = None) -> ssl.SSLContext:
    """A client SSLContext: TLS 1.2+, the daemon's certificate verified against ca_file and its host name;
    cert_file/key_file: this client's certificate (the daemon's --tls-client-ca)."""
    context = ssl.create_default_context(ssl.Purpose.SERVER_AUTH, cafile=ca_file)
    context.minimum_version = ssl.TLSVersion.TLSv1_2
    if cert_file:
        context.load_cert_chain(cert_file, key_file)
    return context


def schema_columns(welcome: "sed_pb2.Welcome") -> Dict[int, List[str]]:
    """{stream: [the tool's column of each value, in order]} from Welcome.schema: fill samples by column
    name with the raw values the tools wrote (the daemon applies the model's transforms)."""
    return {s.stream: list(s.source_columns) for s in welcome.schema}


def sample_from_row(stream: int, t: float, row: Mapping[str, object], columns: Sequence[str]) -> Sample:
    """The Sample of row (a mapping of column name to value, e.g. a csv.DictReader row) for the columns of
    schema_columns(welcome)[stream]; a value None or "" is missing. A column absent from row is a KeyError."""
    values, mask = [], 0
    for i, column in enumerate(columns):
        if column not in row:
            raise KeyError("no column %r for value %d of stream %s" % (column, i, sed_pb2.Stream.Name(stream)))
        v = row[column]
        if v is None or v == "":
            values.append(0.0)
            mask |= 1 << i
        else:
            values.append(float(v))  # type: ignore[arg-type]
    return Sample(stream, t, tuple(values), mask)


SampleLike = Union[Sample, Tuple[int, float, Sequence[float], int]]
Item = Union["sed_pb2.ServerMessage", Gap]


class Client:
    """One session with sed_daemon; Client.connect(...) or Client.observe(...) make one. A context manager:
    `with Client.connect(...) as c:` ends the session on leaving the block (end(): its decisions are
    dropped, client.goodbye keeps the Goodbye) unless the session is over or an exception is leaving,
    then closes the socket."""

    def __init__(self, sock: socket.socket, reconnect: Optional[ReconnectPolicy] = None):
        self._sock: Optional[socket.socket] = sock
        self._buf = bytearray()
        self._eof = False
        self.welcome: Optional["sed_pb2.Welcome"] = None
        self.goodbye: Optional["sed_pb2.Goodbye"] = None  # the Goodbye the caller got
        self.errors: List["sed_pb2.Error"] = []  # non-fatal Errors decisions() passed over
        # StreamNotices decisions() passed over, and the streams the daemon says are absent from the
        # current session now (ABSENT and no RESUMED since; emptied by each Welcome), in stream order.
        self.notices: List["sed_pb2.StreamNotice"] = []
        self.absent_streams: List[int] = []
        self.last_gap: Optional[Gap] = None
        self.reconnects = 0
        self._policy = reconnect or ReconnectPolicy()
        self._policy.validate()
        self._backoff = Backoff(self._policy)
        self._open_args: Optional[tuple] = None  # what a reconnect repeats
        self._first: Optional["sed_pb2.ClientMessage"] = None
        self._ended = False           # end() sent: a close after it is the end, not a loss
        self._shutting_down = ""      # the SHUTTING_DOWN Error's message: its Goodbye is swallowed
        self._pending_goodbye = None
        self._last_decision_t: Optional[float] = None
        self._outage = False
        self._announce = False        # a restored Gap not yet yielded
        self._next_attempt = 0.0
        self._failed: Optional[Exception] = None
        self._ack_timeout: Optional[float] = None  # TCP_USER_TIMEOUT of each connection, seconds
        self._replay: Optional[ReplayBuffer] = None  # replay=True with reconnecting on
        self._dropped_at_loss = 0
        self.samples_resent = 0      # samples the replay sent again to new sessions
        self.decisions_repeated = 0  # decisions a new session made again from the replay, not reported
        self._heartbeat = False
        self._last_send = time.monotonic()
        self.heartbeats = 0

    def __repr__(self) -> str:
        hello = self._first.hello if self._first is not None and self._first.HasField("hello") else None
        state = "reconnecting" if self._outage else ("open" if self._sock is not None and not self._eof else "closed")
        if hello is None and self._first is not None:
            return "<sedmon.Client observer %s reconnects=%d>" % (state, self.reconnects)
        return "<sedmon.Client %s robot_id=%r session_id=%r model=%r reconnects=%d>" % (
            state, hello.robot_id if hello else "", hello.session_id if hello else "",
            self.welcome.model_id if self.welcome is not None else "", self.reconnects)

    # -- opening --------------------------------------------------------------------------------
    @classmethod
    def connect(cls, host: str, port: int, robot_id: str = "", session_id: str = "", model_name: str = "",
                auth_token: str = "", timeout: float = 10.0, tls_ca: Optional[str] = None,
                ssl_context: Optional[ssl.SSLContext] = None, server_hostname: Optional[str] = None,
                lateness_s: Optional[float] = None, reconnect: Optional[ReconnectPolicy] = None,
                ack_timeout: Optional[float] = ACK_TIMEOUT, replay: bool = False,
                heartbeat: bool = True) -> "Client":
        """Connects, says hello and waits for the Welcome (client.welcome). ProtocolError when the daemon
        refuses; OSError (ConnectionError, ssl.SSLError...) when it cannot be reached. No socket is left
        open on failure. ack_timeout: seconds what was sent may go unacknowledged by the daemon's host
        before the connection counts as lost (TCP_USER_TIMEOUT; a link that drops every packet sends no
        FIN or RST, and the kernel alone would retry for about 15 minutes); None: the system's. replay: after a
        reconnect, send the new session the samples of the next decision's window (needs reconnect; the module's
        docstring). heartbeat: keep an idle session open from read() (the module's docstring)."""
        if ack_timeout is not None and not ack_timeout > 0:
            raise ValueError("ack_timeout %r must be above 0 seconds (None: the system's)" % ack_timeout)
        hello = sed_pb2.ClientMessage()
        hello.hello.protocol_version = 1
        hello.hello.robot_id = robot_id
        hello.hello.session_id = session_id
        hello.hello.model_name = model_name
        hello.hello.auth_token = auth_token
        if lateness_s is not None:
            hello.hello.lateness_s = lateness_s
        client = cls(None, reconnect)  # type: ignore[arg-type]
        if replay and not client._policy.enabled:
            raise ValueError("replay=True needs reconnect=ReconnectPolicy(max_attempts >= 1): without reconnecting "
                             "there is no new session to replay to")
        client._open_args = (host, port, timeout, tls_ca, ssl_context, server_hostname)
        client._ack_timeout = ack_timeout
        client._first = hello
        client._heartbeat = heartbeat
        client._open()
        if replay:
            client._replay = ReplayBuffer()
            client._replay.configure(client.welcome)  # type: ignore[arg-type]
        return client

    @classmethod
    def observe(cls, host: str, port: int, robot_id: str = "", auth_token: str = "", observer_id: str = "",
                timeout: float = 10.0, tls_ca: Optional[str] = None, ssl_context: Optional[ssl.SSLContext] = None,
                server_hostname: Optional[str] = None, ended_sessions: bool = False) -> "Client":
        """A read-only observer of every session (or of robot_id's); read its events(). Not reconnected.
        ended_sessions: the catch-up also has the sessions the daemon kept after they ended (a STARTED and an
        ENDED event each, catch_up set, with their totals)."""
        observe = sed_pb2.ClientMessage()
        observe.observe.protocol_version = 1
        observe.observe.auth_token = auth_token
        observe.observe.robot_id = robot_id
        observe.observe.observer_id = observer_id
        observe.observe.ended_sessions = ended_sessions
        client = cls(None)  # type: ignore[arg-type]
        client._open_args = (host, port, timeout, tls_ca, ssl_context, server_hostname)
        client._first = observe
        client._open()
        return client

    def _open(self, first: Optional["sed_pb2.ClientMessage"] = None) -> None:
        """Connect, hello (first, else the first message), Welcome; on any failure the socket is closed before
        the exception leaves."""
        assert self._open_args is not None and self._first is not None
        host, port, timeout, tls_ca, ssl_context, server_hostname = self._open_args
        self._buf = bytearray()
        self._eof = False
        sock = socket.create_connection((host, port), timeout=timeout)
        try:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            if self._ack_timeout is not None:
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_USER_TIMEOUT, int(self._ack_timeout * 1000))
            if ssl_context is None and tls_ca is not None:
                ssl_context = tls_context(tls_ca)
            if ssl_context is not None:
                sock = ssl_context.wrap_socket(sock, server_hostname=server_hostname or host)
        except BaseException:
            sock.close()
            raise
        self._sock = sock
        try:
            self.send(first if first is not None else self._first, _raw=True)
            self._last_send = time.monotonic()
            deadline = time.monotonic() + timeout
            while True:
                message = self._read_once(max(0.0, deadline - time.monotonic()))
                if message is None:
                    raise ProtocolError("no welcome from %s:%d within %.1f s" % (host, port, timeout))
                if message.HasField("welcome"):
                    self.welcome = message.welcome
                    self.absent_streams = []
                    return
                if message.HasField("error") and message.error.fatal:
                    raise ProtocolError("%s: %s" % (sed_pb2.Error.Code.Name(message.error.code), message.error.message),
                                        message.error.code)
        except BaseException:
            self._close_socket()
            raise

    # -- context manager ------------------------------------------------------------------------
    def __enter__(self) -> "Client":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is None and self.session_open:
                self.end()
        finally:
            self.close()

    @property
    def session_open(self) -> bool:
        """A welcomed session the caller has not ended and the daemon has not closed."""
        return (self.welcome is not None and not self._ended and self.goodbye is None and self._failed is None
                and (self._outage or self._sock is not None) and not self._eof)

    @property
    def reconnecting(self) -> bool:
        return self._outage

    # -- sending --------------------------------------------------------------------------------
    def send(self, message: "sed_pb2.ClientMessage", _raw: bool = False) -> None:
        if _raw:
            assert self._sock is not None
            self._sock.sendall(encode_frame(message))
            return
        frame = encode_frame(message)
        if self._failed is not None:
            raise self._failed
        if self._outage and message.HasField("end"):  # no session to end: stop trying to get one
            self._outage = self._announce = False
            self._ended = True
            return
        if self._outage and time.monotonic() >= self._next_attempt:
            self._attempt()
        if self._outage:
            if not message.HasField("samples"):
                raise ConnectionError("not connected: reconnecting (%s)" % self.last_gap.reason)  # type: ignore
            if self._replay is not None:  # kept for the new session; only what overflows the bound is lost
                for sample in message.samples.samples:
                    self._replay.add(sample)
                self.last_gap.samples_dropped = self._replay.dropped - self._dropped_at_loss  # type: ignore
            else:
                self.last_gap.samples_dropped += len(message.samples.samples)  # type: ignore[union-attr]
            return
        if self._sock is None:
            raise ConnectionError("not connected")
        # Kept before sending: what the daemon may not have taken is sent again after a loss.
        if self._replay is not None and message.HasField("samples"):
            for sample in message.samples.samples:
                self._replay.add(sample)
        try:
            self._sock.sendall(frame)
        except OSError as e:
            if not self._may_reconnect():
                raise
            self._lost("sending to the daemon: %s" % (e.strerror or e))
            if self._replay is None:
                self.last_gap.samples_dropped += len(message.samples.samples)  # type: ignore[union-attr]
            return
        self._last_send = time.monotonic()
        if message.HasField("end"):
            self._ended = True

    def heartbeat(self) -> bool:
        """Sends a Heartbeat now; False (nothing sent) when the daemon does not take them (an older daemon:
        Welcome.takes_heartbeat false) or no session is open."""
        if (self.welcome is None or not self.welcome.takes_heartbeat or self._outage or self._sock is None
                or self._eof or self._ended or self.goodbye is not None):
            return False
        message = sed_pb2.ClientMessage()
        message.heartbeat.SetInParent()
        self.send(message)
        self.heartbeats += 1
        return True

    def _heartbeat_due(self) -> Optional[float]:
        """The time.monotonic() at which read() sends the next heartbeat; None when it sends none."""
        if (not self._heartbeat or self.welcome is None or not self.welcome.takes_heartbeat or self._outage
                or self._sock is None or self._eof or self._ended or self.goodbye is not None):
            return None
        idle_ms = self.welcome.limits.idle_timeout_ms
        if idle_ms <= 0:
            return None
        return self._last_send + idle_ms / 1000.0 / HEARTBEATS_PER_IDLE_TIMEOUT

    def send_raw(self, data: bytes) -> None:
        assert self._sock is not None
        self._sock.sendall(data)

    def send_samples(self, samples: Iterable[SampleLike]) -> None:
        """samples: Sample values or (stream, t, values, missing_mask) tuples, in one message. While
        reconnecting they are dropped and counted in last_gap.samples_dropped."""
        self.send(samples_message(samples))

    def end(self, timeout: float = 10.0) -> Tuple[List[Decision], List["sed_pb2.Error"], Optional["sed_pb2.Goodbye"]]:
        """Ends the session; returns (decisions, errors, goodbye) received until the daemon closes: the
        remaining Decisions, the Errors and the Goodbye (protobuf messages). While reconnecting: gives up,
        returns ([], [], None)."""
        message = sed_pb2.ClientMessage()
        message.end.SetInParent()
        self.send(message)
        decisions, errors, goodbye = [], [], None
        for m in self.messages(timeout=timeout):
            if isinstance(m, Gap):
                continue
            if m.HasField("decision"):
                decisions.append(Decision.from_proto(m.decision))
            elif m.HasField("error"):
                errors.append(m.error)
            elif m.HasField("goodbye"):
                goodbye = m.goodbye
        return decisions, errors, goodbye

    # -- reading --------------------------------------------------------------------------------
    def read(self, timeout: float) -> Optional[Item]:
        """The next ServerMessage, a Gap once after a reconnect, or None on timeout or when the daemon
        closed the connection (with reconnect on: when it closed a session that is over)."""
        deadline = time.monotonic() + timeout
        while True:
            if self._failed is not None:
                raise self._failed
            if self._announce:
                self._announce = False
                return self.last_gap
            if self._outage:
                now = time.monotonic()
                if self._next_attempt > deadline:
                    time.sleep(max(0.0, deadline - now))
                    return None
                time.sleep(max(0.0, self._next_attempt - now))
                self._attempt()
                continue
            wait = max(0.0, deadline - time.monotonic())
            due = self._heartbeat_due()
            if due is not None and time.monotonic() >= due:
                self.heartbeat()
                due = self._heartbeat_due()
            woke_for_heartbeat = due is not None and due - time.monotonic() < wait
            if woke_for_heartbeat:
                wait = max(0.0, due - time.monotonic())  # type: ignore[operator]
            try:
                message = self._read_once(wait)
            except (OSError, ProtocolError) as e:
                # A bad frame is not a lost connection: only socket errors are.
                if isinstance(e, ProtocolError) or not self._may_reconnect():
                    raise
                self._lost("reading from the daemon: %s" % (e.strerror or e))
                continue
            if message is None:
                if self._eof and self._may_reconnect():
                    self._lost(self._shutting_down or "the daemon closed the connection without a Goodbye")
                    continue
                if woke_for_heartbeat and not self._eof:
                    continue
                return None
            if message.HasField("notice"):
                self._note_stream(message.notice)
            if not self._policy.enabled:
                if message.HasField("goodbye"):
                    self.goodbye = message.goodbye
                return message
            if message.HasField("decision"):
                # replay: a decision a new session made again from the replayed samples was read before.
                if self._replay is not None and not self._replay.decided(message.decision.t):
                    self.decisions_repeated += 1
                    continue
                self._last_decision_t = message.decision.t
            if (self._may_reconnect() and message.HasField("error") and message.error.fatal
                    and message.error.code == sed_pb2.Error.SHUTTING_DOWN):
                self._shutting_down = "the daemon is shutting down: " + message.error.message
                continue
            if self._shutting_down and message.HasField("goodbye"):
                self._pending_goodbye = message.goodbye
                self._lost(self._shutting_down)
                continue
            if message.HasField("goodbye"):
                self.goodbye = message.goodbye
            return message

    def _note_stream(self, notice: "sed_pb2.StreamNotice") -> None:
        absent = set(self.absent_streams)
        if notice.kind == sed_pb2.StreamNotice.ABSENT:
            absent.add(notice.stream)
        elif notice.kind == sed_pb2.StreamNotice.RESUMED:
            absent.discard(notice.stream)
        self.absent_streams = sorted(absent)

    def messages(self, timeout: float = 0.0) -> Iterator[Item]:
        """Yields ServerMessages (and a Gap after a reconnect) until none arrives within timeout or the
        daemon closes."""
        while True:
            message = self.read(timeout)
            if message is None:
                return
            yield message

    def decisions(self, timeout: float = 0.0) -> Iterator[Union[Decision, Gap]]:
        """Yields the session's Decisions (and a Gap after a reconnect) until none arrives within timeout
        or the session ends (client.goodbye). Non-fatal Errors go to client.errors and StreamNotices to
        client.notices (client.absent_streams says which streams are absent now); a fatal Error raises
        ProtocolError."""
        for m in self.messages(timeout=timeout):
            if isinstance(m, Gap):
                yield m
            elif m.HasField("decision"):
                yield Decision.from_proto(m.decision)
            elif m.HasField("error"):
                if m.error.fatal:
                    raise ProtocolError("%s: %s" % (sed_pb2.Error.Code.Name(m.error.code), m.error.message),
                                        m.error.code)
                self.errors.append(m.error)
            elif m.HasField("notice"):
                self.notices.append(m.notice)

    def events(self, timeout: float = 0.0) -> Iterator["sed_pb2.SessionEvent"]:
        """An observer's SessionEvents until none arrives within timeout, or the daemon ends it
        (a fatal error raises ProtocolError: e.g. RESOURCE_EXHAUSTED when it fell behind)."""
        for m in self.messages(timeout=timeout):
            if isinstance(m, Gap):
                continue
            if m.HasField("event"):
                yield m.event
            elif m.HasField("error") and m.error.fatal:
                raise ProtocolError("%s: %s" % (sed_pb2.Error.Code.Name(m.error.code), m.error.message),
                                    m.error.code)

    def _read_once(self, timeout: float) -> Optional["sed_pb2.ServerMessage"]:
        """The next ServerMessage, or None on timeout or at the end of the stream (self._eof)."""
        deadline = time.monotonic() + timeout
        while True:
            status, payload, consumed = decode_frame(self._buf)
            if status == GOOD:
                del self._buf[:consumed]
                message = sed_pb2.ServerMessage()
                message.ParseFromString(payload)
                return message
            if status == BAD:
                raise ProtocolError(str(payload))
            if self._eof or self._sock is None:
                if self._buf:
                    raise ConnectionError("the daemon closed the connection inside a frame")
                return None
            left = deadline - time.monotonic()
            if left <= 0:
                # Only what is already there.
                self._sock.setblocking(False)
                try:
                    chunk = self._sock.recv(65536)
                except (BlockingIOError, InterruptedError, ssl.SSLWantReadError):
                    return None
                finally:
                    self._sock.setblocking(True)
            else:
                self._sock.settimeout(left)
                try:
                    chunk = self._sock.recv(65536)
                except socket.timeout as e:
                    if e.errno is not None:  # ETIMEDOUT: the kernel gave the connection up (ack_timeout)
                        raise
                    return None
            if not chunk:
                self._eof = True
            self._buf.extend(chunk)

    # -- reconnecting ---------------------------------------------------------------------------
    def _may_reconnect(self) -> bool:
        return (self._policy.enabled and self.welcome is not None and not self._ended and self.goodbye is None
                and self._first is not None and self._first.HasField("hello"))

    def _lost(self, reason: str) -> None:
        self._close_socket()
        now = time.monotonic()
        self.last_gap = Gap(lost_at=now, reason=reason, goodbye=self._pending_goodbye,
                            last_decision_t=self._last_decision_t)
        self._pending_goodbye = None
        if self._replay is not None:
            self._dropped_at_loss = self._replay.dropped
        self._outage = True
        self._announce = False
        self._backoff.reset()
        self._next_attempt = now + self._backoff.next()  # type: ignore[operator]  (enabled: one at least)

    def _attempt(self) -> None:
        gap = self.last_gap
        assert gap is not None and self._open_args is not None
        host, port = self._open_args[0], self._open_args[1]
        first = None
        if self._replay is not None:
            # The replay resends whole blocks: only windows holding an earlier block are partial.
            complete_from = self._replay.complete_from_t()
            if complete_from is not None:
                first = sed_pb2.ClientMessage()
                first.CopyFrom(self._first)
                first.hello.complete_from_t = complete_from
        try:
            self._open(first)
        except ProtocolError as e:
            gap.attempts = self._backoff.attempts
            gap.last_error = str(e)
            if e.code not in _TRANSIENT:
                self._outage = False
                self._failed = ProtocolError("lost the connection to %s:%d (%s); reconnect attempt %d refused: %s"
                                             % (host, port, gap.reason, gap.attempts, e), e.code)
                raise self._failed
        except OSError as e:
            gap.attempts = self._backoff.attempts
            gap.last_error = "%s: %s" % (type(e).__name__, e)
        else:
            gap.attempts = self._backoff.attempts
            gap.restored_at = time.monotonic()
            gap.welcome = self.welcome
            self._outage = False
            self._announce = True
            self._shutting_down = ""
            self._last_decision_t = None
            self.reconnects += 1
            if self._replay is not None:
                self._replay.configure(self.welcome)  # type: ignore[arg-type]
                self._resend()
            return
        delay = self._backoff.next()
        if delay is None:
            self._outage = False
            self._failed = ConnectionError(
                "lost the connection to %s:%d (%s); %d reconnect attempts in %.1f s failed, the last: %s"
                % (host, port, gap.reason, gap.attempts, time.monotonic() - gap.lost_at, gap.last_error))
            raise self._failed
        self._next_attempt = time.monotonic() + delay

    def _resend(self) -> bool:
        """Sends the replay buffer to the new session; a failure is an outage of its own (the buffer is kept)."""
        assert self._replay is not None and self._sock is not None
        again = list(self._replay.samples)
        for i in range(0, len(again), _RESEND_SAMPLES_PER_MESSAGE):
            message = sed_pb2.ClientMessage()
            message.samples.samples.extend(again[i:i + _RESEND_SAMPLES_PER_MESSAGE])
            try:
                self._sock.sendall(encode_frame(message))
            except OSError as e:
                self._lost("sending the replay to the new session: %s" % (e.strerror or e))
                return False
            self.samples_resent += len(message.samples.samples)
        self._last_send = time.monotonic()
        return True

    # -- closing --------------------------------------------------------------------------------
    def _close_socket(self) -> None:
        if self._sock is not None:
            try:
                self._sock.close()
            except OSError:
                pass
            self._sock = None

    def close(self) -> None:
        """Closes the connection and stops any reconnecting."""
        self._outage = self._announce = False
        self._close_socket()
