"""sedmon.ReplayBuffer: what a reconnecting Client sends again to a new session so that no decision is lost
(docs/daemon.md, "Reconnecting"); the same rule as the C++ sed::ReplayBuffer
(infer/client/include/sedmon/replay_buffer.h), which tests/python/sedmon_client_test.py holds it to.

It keeps, in the order given, the samples of every block a decision not yet read may still read: the blocks
from (last decision's block - window blocks + 2) on, where a window is tau / block + 1 blocks (Welcome.tau,
Welcome.block_seconds). Sent again in that order they give the new session's integrator the same blocks, so
its first full window is the one after the last decision read, and that decision equals the lost daemon's.
At most max_samples are kept while no decision trims them, the oldest whole blocks dropped first and counted
(the decisions whose windows held them are then not rebuilt). decided(t) says whether a decision is new, so
one the new session makes again is not reported twice. Pure: no socket, no clock. Not thread-safe."""

import math
from collections import deque
from typing import Deque, Optional

from . import sed_pb2

# Samples a ReplayBuffer keeps at most (about 6 minutes of the four streams): the C++ kMaxReplaySamples.
MAX_REPLAY_SAMPLES = 50000


class ReplayBuffer:
    def __init__(self, max_samples: int = MAX_REPLAY_SAMPLES):
        if max_samples < 1:
            raise ValueError("max_samples %r must be at least 1" % max_samples)
        self.max_samples = max_samples
        self.block_seconds = 0.5
        self.window_blocks = 0  # 0: not configured (nothing trimmed but by max_samples)
        self.samples: Deque["sed_pb2.Sample"] = deque()
        self.last_decision_t: Optional[float] = None
        self.keep_from_block: Optional[int] = None  # None: every block is kept
        self.dropped = 0  # samples dropped over max_samples since construction or clear()

    def _block_of(self, t: float) -> int:
        # The daemon's integrator's formula (block_integrator.cc BlockIndexOf), with the Welcome's block.
        return math.floor(t / self.block_seconds)

    def configure(self, welcome: "sed_pb2.Welcome") -> None:
        """The session's window, from its Welcome; again after each reconnect."""
        if welcome.block_seconds > 0:
            self.block_seconds = welcome.block_seconds
        self.window_blocks = int(round(welcome.tau / self.block_seconds)) + 1
        if self.last_decision_t is not None:
            self._trim_after(self.last_decision_t)

    def add(self, sample: "sed_pb2.Sample") -> bool:
        """A sample given to the session (sent, or to be sent once connected), in sending order; a copy is
        kept. False (not kept) when its block is before every block a decision to come reads."""
        if self.keep_from_block is not None and self._block_of(sample.t) < self.keep_from_block:
            return False
        kept = sed_pb2.Sample()
        kept.CopyFrom(sample)
        self.samples.append(kept)
        while len(self.samples) > self.max_samples:
            # Whole blocks go, the oldest first: a rebuilt window is right or not rebuilt, never part of a block.
            first = self._block_of(self.samples[0].t) + 1
            self.keep_from_block = first if self.keep_from_block is None else max(self.keep_from_block, first)
            before = len(self.samples)
            self._trim()
            self.dropped += before - len(self.samples)
        return True

    def decided(self, t: float) -> bool:
        """A decision read: True when it is new (t above every t given before), False for one already had."""
        if self.last_decision_t is not None and not t > self.last_decision_t:
            return False
        self.last_decision_t = t
        if self.window_blocks > 0:
            self._trim_after(t)
        return True

    def complete_from_t(self) -> Optional[float]:
        """For a new session's Hello.complete_from_t: the start of the first block kept whole; None while every
        block is kept (the session's own start decides)."""
        if self.keep_from_block is None:
            return None
        first = self.keep_from_block
        if self.samples:
            first = max(first, self._block_of(self.samples[0].t))
        return first * self.block_seconds

    def clear(self) -> None:
        """Forgets samples and decisions: a new session."""
        self.samples.clear()
        self.last_decision_t = None
        self.keep_from_block = None
        self.dropped = 0

    def _trim_after(self, t: float) -> None:
        # The next decision is about block _block_of(t) + 1; its window starts window_blocks - 1 before it.
        start = self._block_of(t) + 2 - self.window_blocks
        if self.keep_from_block is None or start > self.keep_from_block:
            self.keep_from_block = start
            self._trim()

    def _trim(self) -> None:
        keep = self.keep_from_block
        if keep is None:
            return
        while self.samples and self._block_of(self.samples[0].t) < keep:
            self.samples.popleft()
        if any(self._block_of(s.t) < keep for s in self.samples):  # a lagging stream's older samples
            self.samples = deque(s for s in self.samples if self._block_of(s.t) >= keep)

    def __repr__(self) -> str:
        return "<sedmon.ReplayBuffer samples=%d keep_from_block=%s last_decision_t=%s dropped=%d>" % (
            len(self.samples), self.keep_from_block, self.last_decision_t, self.dropped)
