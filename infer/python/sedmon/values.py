"""The values a robot program handles: Sample and Decision (to and from their protobuf messages), the
reconnect policy and its backoff (the same fields and formula as infer/client/include/sedmon/reconnect.h, in seconds), and
Gap, what the client reports of one outage."""

import math
import random
from dataclasses import dataclass, field
from typing import Iterator, List, Optional, Sequence, Tuple

from . import sed_pb2


@dataclass(frozen=True)
class Sample:
    """One sample of one stream: the raw values its tool wrote, in Welcome.schema's order; bit i of
    missing_mask marks value i missing (to_proto also marks a NaN or None value missing)."""
    stream: int  # sed_pb2.STREAM_ROBOT, ...
    t: float     # seconds on the robot's clock
    values: Sequence[Optional[float]]
    missing_mask: int = 0

    def to_proto(self) -> "sed_pb2.Sample":
        s = sed_pb2.Sample(stream=self.stream, t=self.t, missing_mask=self.missing_mask)
        for i, v in enumerate(self.values):
            if v is None or math.isnan(v):
                s.missing_mask |= 1 << i
                v = 0.0
            s.values.append(v)
        return s

    @classmethod
    def from_proto(cls, s: "sed_pb2.Sample") -> "Sample":
        return cls(stream=s.stream, t=s.t, values=tuple(s.values), missing_mask=s.missing_mask)

    def __iter__(self) -> Iterator:
        """(stream, t, values, missing_mask): a Sample unpacks like the tuples send_samples also takes."""
        return iter((self.stream, self.t, self.values, self.missing_mask))


@dataclass(frozen=True)
class Decision:
    """One decision (proto Decision): t is the start of the window's last block, t_label = t - eta."""
    t: float
    t_label: float
    p_sed: float
    label: int
    missing_fraction: float = 0.0
    server_us: int = 0
    # Provenance (proto Decision): per stream (robot, openface, opensmile, dialog) the share of the window's blocks
    # with a sample of it (empty from a daemon before provenance); partial: the window holds a block that began
    # before the session's samples; late_samples: samples of its blocks dropped as late.
    coverage: Tuple[float, ...] = ()
    partial: bool = False
    late_samples: int = 0

    def to_proto(self) -> "sed_pb2.Decision":
        return sed_pb2.Decision(t=self.t, t_label=self.t_label, p_sed=self.p_sed, label=self.label,
                                missing_fraction=self.missing_fraction, server_us=self.server_us,
                                coverage=list(self.coverage), partial=self.partial, late_samples=self.late_samples)

    @classmethod
    def from_proto(cls, d: "sed_pb2.Decision") -> "Decision":
        return cls(t=d.t, t_label=d.t_label, p_sed=d.p_sed, label=d.label, missing_fraction=d.missing_fraction,
                   server_us=d.server_us, coverage=tuple(d.coverage), partial=d.partial, late_samples=d.late_samples)


@dataclass(frozen=True)
class ReconnectPolicy:
    """When a connection lost after the Welcome is replaced by a new session (infer/client/include/sedmon/reconnect.h, in
    seconds). max_attempts 0 (the default) is off: a lost connection ends the stream as before."""
    max_attempts: int = 0        # attempts per outage
    initial_backoff: float = 0.1  # delay before the first attempt
    max_backoff: float = 2.0      # the delay grows by multiplier up to this
    multiplier: float = 2.0
    jitter: float = 0.5           # each delay is drawn uniformly from [d * (1 - jitter), d]
    seed: Optional[int] = None    # None: the system's randomness; tests pass a fixed seed

    @property
    def enabled(self) -> bool:
        return self.max_attempts > 0

    def validate(self) -> None:
        """ValueError naming the field: attempts >= 0, 0 < initial <= max, multiplier >= 1, 0 <= jitter <= 1."""
        if self.max_attempts < 0:
            raise ValueError("reconnect policy: max_attempts %d is negative (0 turns reconnecting off)"
                             % self.max_attempts)
        if not self.initial_backoff > 0:
            raise ValueError("reconnect policy: initial_backoff %r must be above 0" % self.initial_backoff)
        if not self.max_backoff >= self.initial_backoff:
            raise ValueError("reconnect policy: max_backoff %r is below initial_backoff %r"
                             % (self.max_backoff, self.initial_backoff))
        if not (self.multiplier >= 1 and math.isfinite(self.multiplier)):
            raise ValueError("reconnect policy: multiplier %r must be a finite number of at least 1" % self.multiplier)
        if not 0 <= self.jitter <= 1:
            raise ValueError("reconnect policy: jitter %r must be in [0, 1]" % self.jitter)

    def ceiling(self, attempt: int) -> float:
        """The undrawn delay before attempt `attempt` (1-based): min(max, initial * multiplier^(attempt-1))."""
        d = self.initial_backoff
        for _ in range(1, attempt):
            if d >= self.max_backoff:
                break
            d *= self.multiplier
        return min(d, self.max_backoff)


def message_summary(message) -> str:
    """A protobuf message in one short line: a Welcome or Goodbye by the fields a person reads first (a
    Welcome's schema alone is some 200 lines in text format), any other message as text in one line."""
    if message is None:
        return "None"
    name = type(message).__name__
    if name == "Welcome":
        return "<Welcome model_id=%r tau=%g eta=%g threshold=%g>" % (
            message.model_id, message.tau, message.eta, message.threshold)
    if name == "Goodbye":
        return "<Goodbye reason=%r decisions_sent=%d samples_received=%d>" % (
            message.reason, message.decisions_sent, message.samples_received)
    from google.protobuf import text_format  # the runtime __init__ checked for
    return "<%s %s>" % (name, text_format.MessageToString(message, as_one_line=True))


class Backoff:
    """The delays of one connection's outages (infer/client/include/sedmon/reconnect.h Backoff). Not thread-safe."""

    def __init__(self, policy: ReconnectPolicy):
        policy.validate()
        self.policy = policy
        self.attempts = 0
        self._random = random.Random(policy.seed)

    def next(self) -> Optional[float]:
        """The delay in seconds before the next attempt; None once max_attempts are used."""
        if self.attempts >= self.policy.max_attempts:
            return None
        self.attempts += 1
        d = self.policy.ceiling(self.attempts)
        return self._random.uniform(d * (1 - self.policy.jitter), d) if self.policy.jitter > 0 else d

    def reset(self) -> None:
        """After a successful reconnect: the next outage starts at initial_backoff again."""
        self.attempts = 0

    def __repr__(self) -> str:
        return "Backoff(attempts=%d, policy=%r)" % (self.attempts, self.policy)


@dataclass
class Gap:
    """One outage as the client saw it; yielded once by read()/messages()/decisions() when the new session
    is open (client.last_gap holds it too). Times are time.monotonic()."""
    lost_at: float
    reason: str                          # why the connection was lost
    restored_at: Optional[float] = None  # the new session's Welcome; None while reconnecting or given up
    attempts: int = 0                    # connect + hello attempts of this outage
    samples_dropped: int = 0             # given to send_samples while disconnected (never queued)
    last_error: str = ""                 # the last failed attempt's error
    goodbye: Optional["sed_pb2.Goodbye"] = None  # the lost session's, when the daemon was shutting down
    last_decision_t: Optional[float] = None       # t of the lost session's last decision read
    welcome: Optional["sed_pb2.Welcome"] = None   # the new session's

    def __repr__(self) -> str:
        """One line: the Welcome and Goodbye by their main fields (the generated repr printed the whole Welcome)."""
        return ("Gap(lost_at=%.3f, reason=%r, restored_at=%s, attempts=%d, samples_dropped=%d, last_error=%r, "
                "goodbye=%s, last_decision_t=%s, welcome=%s)"
                % (self.lost_at, self.reason, "None" if self.restored_at is None else "%.3f" % self.restored_at,
                   self.attempts, self.samples_dropped, self.last_error, message_summary(self.goodbye),
                   self.last_decision_t, message_summary(self.welcome)))

    @property
    def restored(self) -> bool:
        return self.restored_at is not None

    @property
    def duration(self) -> Optional[float]:
        return None if self.restored_at is None else self.restored_at - self.lost_at


def samples_message(samples) -> "sed_pb2.ClientMessage":
    """A ClientMessage of Samples from Sample values or (stream, t, values, missing_mask) tuples."""
    message = sed_pb2.ClientMessage()
    out: List = []
    for s in samples:
        out.append((s if isinstance(s, Sample) else Sample(*s)).to_proto())
    message.samples.samples.extend(out)
    return message
