"""sedmon: the Python client of sed_daemon (proto/sed.proto; docs/daemon.md, "Clients").

    import sedmon
    with sedmon.Client.connect("127.0.0.1", 7450, robot_id="pepper-3") as client:
        columns = sedmon.schema_columns(client.welcome)[sedmon.STREAM_ROBOT]
        client.send_samples([sedmon.sample_from_row(sedmon.STREAM_ROBOT, 12.3, row, columns)])  # raw values
        for decision in client.decisions(timeout=0.1):   # sedmon.Decision (or a sedmon.Gap after a reconnect)
            print(decision.t, decision.p_sed, decision.label)

Needs Debian's python3-protobuf (without it, `import sedmon` is an ImportError naming that package); the
generated protocol module is sedmon.sed_pb2 (also sedmon.pb). Every value type prints in one line. An
observer (read-only; docs/daemon.md, "Observers"): Client.observe(host, port, auth_token=...).events().
Over TLS: connect(..., tls_ca="ca.pem") or ssl_context=tls_context(ca, cert, key) for mutual TLS.
Reconnecting is opt-in: connect(..., reconnect=ReconnectPolicy(max_attempts=10)) (sedmon.client).
"""

try:  # first, so that a missing runtime is named by its Debian package, not as "No module named 'google'"
    import google.protobuf  # noqa: F401
except ImportError as e:
    raise ImportError("sedmon needs the protobuf runtime, Debian package python3-protobuf "
                      "(apt-get install python3-protobuf): %s" % e, name=e.name, path=e.path) from e

from . import sed_pb2
from . import sed_pb2 as pb
from .client import Client, ProtocolError, sample_from_row, schema_columns, tls_context
from .framing import BAD, GOOD, MAX_FRAME_BYTES, NEED_MORE, decode_frame, encode_frame, encode_varint32
from .replay import MAX_REPLAY_SAMPLES, ReplayBuffer
from .values import Backoff, Decision, Gap, ReconnectPolicy, Sample

STREAM_ROBOT = sed_pb2.STREAM_ROBOT
STREAM_OPENFACE = sed_pb2.STREAM_OPENFACE
STREAM_OPENSMILE = sed_pb2.STREAM_OPENSMILE
STREAM_DIALOG = sed_pb2.STREAM_DIALOG

__all__ = [
    "BAD", "Backoff", "Client", "Decision", "GOOD", "Gap", "MAX_FRAME_BYTES", "MAX_REPLAY_SAMPLES", "NEED_MORE",
    "ProtocolError", "ReconnectPolicy", "ReplayBuffer", "STREAM_DIALOG", "STREAM_OPENFACE", "STREAM_OPENSMILE", "STREAM_ROBOT", "Sample",
    "decode_frame", "encode_frame", "encode_varint32", "pb", "sample_from_row", "schema_columns", "sed_pb2",
    "tls_context",
]
