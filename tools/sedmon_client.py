"""sedmon_client: a small Python client of sed_daemon (proto/sed.proto, docs/daemon.md).

Uses Debian's python3-protobuf and the bindings generated from the same .proto (build/python/sed_pb2.py;
put that folder on sys.path or PYTHONPATH). Framing is protobuf's delimited form: a varint32 length,
then the message; decode_frame is a pure function over bytes, like the C++ decoder.

    client = Client.connect("127.0.0.1", 7450, robot_id="pepper-3", session_id="visit-17")
    print(client.welcome.model_id, client.welcome.tau)
    columns = schema_columns(client.welcome)     # the tools' column names, per stream
    client.send_samples([sample_from_row(sed_pb2.STREAM_OPENFACE, 12.30, openface_row,
                                         columns[sed_pb2.STREAM_OPENFACE])])  # raw values, as written
    for message in client.messages(timeout=0.0):
        if message.HasField("decision"): ...
    client.end()            # the remaining decisions, then Goodbye

An observer (read-only; docs/daemon.md, "Observers") sees every session's start, decisions and end:

    observer = Client.observe("127.0.0.1", 7450, auth_token=token)     # robot_id="pepper-3": one robot
    for event in observer.events(timeout=1.0):                          # sed_pb2.SessionEvent
        if event.kind == sed_pb2.SessionEvent.DECISION: print(event.robot_id, event.decision.p_sed)

Over TLS (the daemon's --tls-cert): connect(..., tls_ca="ca.pem") verifies the daemon's certificate
against that CA and the host name (or server_hostname=); ssl_context= takes a prepared
ssl.SSLContext instead (e.g. with load_cert_chain for the daemon's --tls-client-ca). TLS 1.2 or newer.
"""

import socket
import ssl
import time

import sed_pb2  # generated from proto/sed.proto

MAX_FRAME_BYTES = 1 << 20  # infer/limits.h kMaxFrameBytes
GOOD, NEED_MORE, BAD = "good", "need-more", "bad"


class ProtocolError(Exception):
    """The daemon refused the session or sent something that is not a frame."""


def encode_varint32(value):
    out = bytearray()
    while value >= 0x80:
        out.append((value & 0x7F) | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


def encode_frame(message):
    payload = message.SerializeToString()
    if len(payload) > MAX_FRAME_BYTES:
        raise ValueError("message of %d bytes exceeds the %d-byte frame limit" % (len(payload), MAX_FRAME_BYTES))
    return encode_varint32(len(payload)) + payload


def decode_frame(buf, max_frame_bytes=MAX_FRAME_BYTES):
    """Returns (GOOD, payload, consumed), (NEED_MORE, None, 0) or (BAD, error, 0)."""
    length = 0
    for i in range(5):
        if i >= len(buf):
            return NEED_MORE, None, 0
        byte = buf[i]
        if i == 4 and byte & 0xF0:
            return BAD, "frame length is not a varint32", 0
        length |= (byte & 0x7F) << (7 * i)
        if not byte & 0x80:
            header = i + 1
            break
    if length > max_frame_bytes:
        return BAD, "frame length %d exceeds the maximum of %d bytes" % (length, max_frame_bytes), 0
    if len(buf) - header < length:
        return NEED_MORE, None, 0
    return GOOD, bytes(buf[header:header + length]), header + length


def tls_context(ca_file, cert_file=None, key_file=None):
    """A client SSLContext: TLS 1.2+, the daemon's certificate verified against ca_file and its host name;
    cert_file/key_file: this client's certificate (the daemon's --tls-client-ca)."""
    context = ssl.create_default_context(ssl.Purpose.SERVER_AUTH, cafile=ca_file)
    context.minimum_version = ssl.TLSVersion.TLSv1_2
    if cert_file:
        context.load_cert_chain(cert_file, key_file)
    return context


def schema_columns(welcome):
    """{stream: [the tool's column of each value, in order]} from Welcome.schema: fill samples by column
    name with the raw values the tools wrote (the daemon applies the model's transforms)."""
    return {s.stream: list(s.source_columns) for s in welcome.schema}


def sample_from_row(stream, t, row, columns):
    """(stream, t, values, missing_mask) from row, a mapping of column name to value, for the columns of
    schema_columns(welcome)[stream]; a value None or "" is missing. A column absent from row is an error."""
    values, mask = [], 0
    for i, column in enumerate(columns):
        if column not in row:
            raise KeyError("no column %r for value %d of stream %s" % (column, i, sed_pb2.Stream.Name(stream)))
        v = row[column]
        if v is None or v == "":
            values.append(0.0)
            mask |= 1 << i
        else:
            values.append(float(v))
    return stream, t, values, mask


class Client:
    """One session with sed_daemon. Not thread-safe."""

    def __init__(self, sock):
        self._sock = sock
        self._buf = bytearray()
        self._eof = False
        self.welcome = None

    @classmethod
    def connect(cls, host, port, robot_id="", session_id="", model_name="", auth_token="", timeout=10.0,
                tls_ca=None, ssl_context=None, server_hostname=None, lateness_s=None):
        hello = sed_pb2.ClientMessage()
        hello.hello.protocol_version = 1
        hello.hello.robot_id = robot_id
        hello.hello.session_id = session_id
        hello.hello.model_name = model_name
        hello.hello.auth_token = auth_token
        if lateness_s is not None:
            hello.hello.lateness_s = lateness_s
        return cls._open(host, port, hello, timeout, tls_ca, ssl_context, server_hostname)

    @classmethod
    def observe(cls, host, port, robot_id="", auth_token="", observer_id="", timeout=10.0,
                tls_ca=None, ssl_context=None, server_hostname=None):
        """A read-only observer of every session (or of robot_id's); read its events()."""
        observe = sed_pb2.ClientMessage()
        observe.observe.protocol_version = 1
        observe.observe.auth_token = auth_token
        observe.observe.robot_id = robot_id
        observe.observe.observer_id = observer_id
        return cls._open(host, port, observe, timeout, tls_ca, ssl_context, server_hostname)

    @classmethod
    def _open(cls, host, port, first, timeout, tls_ca, ssl_context, server_hostname):
        sock = socket.create_connection((host, port), timeout=timeout)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        if ssl_context is None and tls_ca is not None:
            ssl_context = tls_context(tls_ca)
        if ssl_context is not None:
            try:
                sock = ssl_context.wrap_socket(sock, server_hostname=server_hostname or host)
            except (ssl.SSLError, OSError):
                sock.close()
                raise
        client = cls(sock)
        try:
            client.send(first)
            deadline = time.monotonic() + timeout
            while True:
                message = client.read(max(0.0, deadline - time.monotonic()))
                if message is None:
                    raise ProtocolError("no welcome from %s:%d within %.1f s" % (host, port, timeout))
                if message.HasField("welcome"):
                    client.welcome = message.welcome
                    return client
                if message.HasField("error") and message.error.fatal:
                    raise ProtocolError("%s: %s" % (sed_pb2.Error.Code.Name(message.error.code),
                                                    message.error.message))
        except BaseException:
            client.close()
            raise

    def events(self, timeout=0.0):
        """An observer's SessionEvents until none arrives within timeout, or the daemon ends it
        (a fatal error raises ProtocolError: e.g. RESOURCE_EXHAUSTED when it fell behind)."""
        for m in self.messages(timeout=timeout):
            if m.HasField("event"):
                yield m.event
            elif m.HasField("error") and m.error.fatal:
                raise ProtocolError("%s: %s" % (sed_pb2.Error.Code.Name(m.error.code), m.error.message))

    def send(self, message):
        self._sock.sendall(encode_frame(message))

    def send_raw(self, data):
        self._sock.sendall(data)

    def send_samples(self, samples):
        """samples: iterable of (stream, t, values, missing_mask)."""
        message = sed_pb2.ClientMessage()
        for stream, t, values, mask in samples:
            s = message.samples.samples.add()
            s.stream = stream
            s.t = t
            s.values.extend(values)
            s.missing_mask = mask
        self.send(message)

    def end(self, timeout=10.0):
        """Ends the session; returns (decisions, errors, goodbye) received until the daemon closes."""
        message = sed_pb2.ClientMessage()
        message.end.SetInParent()
        self.send(message)
        decisions, errors, goodbye = [], [], None
        for m in self.messages(timeout=timeout):
            if m.HasField("decision"):
                decisions.append(m.decision)
            elif m.HasField("error"):
                errors.append(m.error)
            elif m.HasField("goodbye"):
                goodbye = m.goodbye
        return decisions, errors, goodbye

    def read(self, timeout):
        """The next ServerMessage, or None on timeout or when the daemon closed the connection."""
        deadline = time.monotonic() + timeout
        while True:
            status, payload, consumed = decode_frame(self._buf)
            if status == GOOD:
                del self._buf[:consumed]
                message = sed_pb2.ServerMessage()
                message.ParseFromString(payload)
                return message
            if status == BAD:
                raise ProtocolError(payload)
            if self._eof:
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
                except socket.timeout:
                    return None
            if not chunk:
                self._eof = True
            self._buf.extend(chunk)

    def messages(self, timeout=0.0):
        """Yields ServerMessages until none arrives within timeout (or the daemon closes)."""
        while True:
            message = self.read(timeout)
            if message is None:
                return
            yield message

    def close(self):
        try:
            self._sock.close()
        except OSError:
            pass
