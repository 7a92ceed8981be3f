"""sedmon.ReplayBuffer (infer/python/sedmon/replay.py) held to the C++ sed::ReplayBuffer's rule: the cases of
tests/infer/replay_buffer_test.cc, the same inputs and the same expected samples. Pure: no daemon."""

import math
import os
import sys
import unittest

BIN = os.environ.get("SED_BINARY_DIR", "build")
sys.path.insert(0, os.environ.get("SED_PYTHON_DIR", os.path.join(BIN, "python")))  # the sedmon package

import sedmon  # noqa: E402
from sedmon import sed_pb2  # noqa: E402


def welcome_with(tau, block_seconds=0.5):
    w = sed_pb2.Welcome()
    w.tau = tau
    w.block_seconds = block_seconds
    w.lateness_s = 0.5
    return w


def sample_at(stream, t):
    s = sed_pb2.Sample()
    s.stream = stream
    s.t = t
    s.values.append(t)
    return s


def stream(end, lag=0.3):
    """Robot samples every 0.1 s and OpenFace every 0.05 s, OpenFace lagging by up to lag s (the merged order a
    bridge sends within its lateness), from t = 0 to end."""
    out, robot, face = [], 0, 0
    while True:
        tr, tf = robot * 0.1, face * 0.05
        if tr > end and tf > end:
            return out
        if tr <= end and tr <= tf + lag:
            out.append(sample_at(sed_pb2.STREAM_ROBOT, tr))
            robot += 1
        else:
            out.append(sample_at(sed_pb2.STREAM_OPENFACE, tf))
            face += 1


def block(t):
    return math.floor(t / 0.5)


class ReplayBufferTest(unittest.TestCase):
    def test_keeps_every_sample_until_the_first_decision(self):
        b = sedmon.ReplayBuffer()
        b.configure(welcome_with(2.0))
        self.assertEqual(b.window_blocks, 5)
        given = stream(3.0)
        for s in given:
            b.add(s)
        self.assertEqual([s.t for s in b.samples], [s.t for s in given])
        self.assertIsNone(b.last_decision_t)

    def test_a_decision_trims_to_the_next_decisions_window(self):
        b = sedmon.ReplayBuffer()
        b.configure(welcome_with(2.0))  # 5 blocks a window
        every = stream(20.0)
        given = 0
        t = 2.0
        while t <= 18.0:
            while given < len(every) and every[given].t < t + 0.5 + 0.5:  # the decision's block end + lateness
                b.add(every[given])
                given += 1
            self.assertTrue(b.decided(t))
            following = block(t) + 1
            self.assertEqual(b.keep_from_block, following - 4)
            want = [s.t for s in every[:given] if block(s.t) >= following - 4]
            self.assertEqual([s.t for s in b.samples], want, "t=%g" % t)
            for s in b.samples:  # the bound: the window's blocks and the open ones
                self.assertGreaterEqual(s.t, (following - 4) * 0.5)
                self.assertLess(s.t, t + 1.5)
            t += 0.5

    def test_a_sample_of_a_trimmed_block_is_not_kept(self):
        b = sedmon.ReplayBuffer()
        b.configure(welcome_with(1.0))  # 3 blocks
        b.add(sample_at(sed_pb2.STREAM_ROBOT, 3.0))
        self.assertTrue(b.decided(3.0))  # the next, at 3.5, reads blocks from 2.5
        self.assertFalse(b.add(sample_at(sed_pb2.STREAM_OPENFACE, 2.4)))
        self.assertTrue(b.add(sample_at(sed_pb2.STREAM_OPENFACE, 2.5)))
        self.assertEqual([s.t for s in b.samples], [3.0, 2.5])

    def test_a_decision_is_new_once_and_only_above_the_last(self):
        b = sedmon.ReplayBuffer()
        b.configure(welcome_with(2.0))
        reported = []
        for t in (2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 4.0, 4.5, 5.0, 5.5):  # a reconnect makes 4.0 and 4.5 again
            if b.decided(t):
                reported.append(t)
        self.assertEqual(reported, [2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5])
        self.assertEqual(b.last_decision_t, 5.5)
        self.assertFalse(b.decided(5.5))
        self.assertFalse(b.decided(1.0))

    def test_over_max_samples_the_oldest_whole_blocks_go(self):
        b = sedmon.ReplayBuffer(max_samples=100)
        b.configure(welcome_with(2.0))
        every = stream(30.0)  # 30 samples a second, no decision
        for s in every:
            b.add(s)
        self.assertLessEqual(len(b.samples), 100)
        self.assertEqual(b.dropped + len(b.samples), len(every))
        self.assertEqual(sum(block(s.t) >= b.keep_from_block for s in every), len(b.samples))  # whole blocks
        self.assertGreater(b.keep_from_block, 0)
        exact = sedmon.ReplayBuffer(max_samples=len(every))
        for s in every:
            exact.add(s)
        self.assertEqual((exact.dropped, len(exact.samples)), (0, len(every)))
        with self.assertRaisesRegex(ValueError, "at least 1"):
            sedmon.ReplayBuffer(max_samples=0)

    def test_clear_forgets_samples_and_decisions(self):
        b = sedmon.ReplayBuffer()
        b.configure(welcome_with(2.0))
        b.add(sample_at(sed_pb2.STREAM_ROBOT, 10.0))
        self.assertTrue(b.decided(10.0))
        b.clear()
        self.assertEqual(len(b.samples), 0)
        self.assertIsNone(b.last_decision_t)
        b.add(sample_at(sed_pb2.STREAM_ROBOT, 0.0))
        self.assertEqual(len(b.samples), 1)
        self.assertTrue(b.decided(2.0))

    def test_a_decision_given_before_the_welcome_trims_once_configured(self):
        b = sedmon.ReplayBuffer()
        self.assertTrue(b.decided(10.0))
        b.configure(welcome_with(2.0))
        self.assertEqual(b.keep_from_block, 21 + 1 - 5)
        self.assertFalse(b.add(sample_at(sed_pb2.STREAM_ROBOT, 8.45)))
        self.assertTrue(b.add(sample_at(sed_pb2.STREAM_ROBOT, 8.5)))
        self.assertEqual(b.complete_from_t(), 17 * 0.5)  # Hello.complete_from_t: block 17 is whole
        self.assertFalse(b.decided(10.0))
        self.assertTrue(b.decided(10.5))
        self.assertEqual(b.complete_from_t(), 18 * 0.5)

    def test_unconfigured_trims_nothing_but_the_limit(self):
        b = sedmon.ReplayBuffer()
        for s in stream(5.0):
            b.add(s)
        n = len(b.samples)
        self.assertTrue(b.decided(4.0))
        self.assertEqual(len(b.samples), n)
        self.assertIsNone(b.complete_from_t())
        self.assertNotIn("\n", repr(b))

    def test_a_kept_sample_is_a_copy(self):
        b = sedmon.ReplayBuffer()
        s = sample_at(sed_pb2.STREAM_ROBOT, 1.0)
        b.add(s)
        s.t = 99.0  # the caller reuses its message
        self.assertEqual(b.samples[0].t, 1.0)


if __name__ == "__main__":
    unittest.main()
