"""Loop health of the 1 kHz loop as the plant sees it: rate, freshness, latency.

The plant records when it published state k (stamp → index, wall time) and, for each command,
which state it was computed from (its stamp). A cycle is *fresh* when the voltage held over
it was computed from a state at most one cycle old (index ≥ k − 1); latency is the wall time
from publishing a state to receiving the command computed from it.
"""
from __future__ import annotations

import time
from collections import OrderedDict, deque

import numpy as np


#: command age bins (cycles) of the histogram; the last bin counts that many or more
AGE_BINS = 6


class LoopHealth:
    """Counters and windows behind the plant's health report (and its end-of-run summary).

    Command age at the moment a command is applied: how many cycles older than the state
    being stepped from is the state it was computed from (0: the newest, 1: one cycle old,
    … ; no command at all counts as ``none``).
    """

    def __init__(self, dt: float, window: int = 5000):
        self.dt = dt
        self._sent: OrderedDict[int, tuple[int, float]] = OrderedDict()
        self._latency = deque(maxlen=window)
        self._fresh = deque(maxlen=window)
        self.newest_source = -1      # index of the newest state a command was computed from
        self.k = 0
        self.steps = 0
        self.stale = 0
        self.resends = 0
        self.ages = np.zeros(AGE_BINS, dtype=np.int64)
        self.no_command = 0
        self.latency_max_s = 0.0
        self.latencies = 0
        self.waiting = 0             # realtime cycles before the first command
        self.late_ticks = 0          # realtime timer callbacks that had to integrate > 1 period
        self._t0 = time.monotonic()
        self._steps0 = 0
        self._start = (self._t0, 0)
        self._last_published = self._t0

    def published(self, stamp: int, k: int) -> None:
        if k == 0:   # the run starts at its first state (not when the node was built)
            self._start = (time.monotonic(), 0)
        self.k = k
        self._last_published = time.monotonic()
        self._sent[stamp] = (k, self._last_published)
        while len(self._sent) > 2000:
            self._sent.popitem(last=False)

    def begin(self) -> None:
        """The run starts now, at state k (a realtime clock that waited for a recorder)."""
        self._start = (time.monotonic(), self.k)

    def command(self, source_stamp: int) -> None:
        sent = self._sent.get(source_stamp)
        if sent is not None:
            self.newest_source = max(self.newest_source, sent[0])
            latency = time.monotonic() - sent[1]
            self._latency.append(latency)
            self.latency_max_s = max(self.latency_max_s, latency)
            self.latencies += 1

    def tick(self, applied: bool = True) -> None:
        """Realtime: about to step from state k with the held command (``applied`` False: none
        is held, e.g. after the command timeout). Cycles before the first command ever came
        (the graph still starting) are not the loop's: they are not counted."""
        if self.newest_source < 0:
            self.waiting += 1
            return
        fresh = applied and self.newest_source >= self.k - 1
        self._fresh.append(fresh)
        self.stale += not fresh
        self.steps += 1
        if not applied:
            self.no_command += 1
        else:
            self.ages[min(self.k - self.newest_source, AGE_BINS - 1)] += 1

    def snapshot(self) -> dict:
        """Numbers since the last snapshot (rate) and over the recent window."""
        now = time.monotonic()
        done = self.k
        rate = (done - self._steps0) / max(now - self._t0, 1e-9)
        self._t0, self._steps0 = now, done
        lat = np.array(self._latency) * 1e3
        out = {"step": done, "rate_hz": rate, "realtime_factor": rate * self.dt,
               "resends": self.resends, "late_ticks": self.late_ticks}
        if self._fresh:
            out["fresh_fraction"] = float(np.mean(self._fresh))
            out["stale_cycles"] = self.stale
        if len(lat):
            out["latency_p50_ms"] = float(np.percentile(lat, 50))
            out["latency_p99_ms"] = float(np.percentile(lat, 99))
            out["latency_max_ms"] = self.latency_max_s * 1e3
        if self.steps:
            out.update({f"age_{a}{'+' if a == AGE_BINS - 1 else ''}": int(n)
                        for a, n in enumerate(self.ages)})
            out["age_none"] = self.no_command
        return out

    def summary(self) -> dict:
        """The whole run: steps, mean rate (from the run's start to its newest state, so a
        stopped run gives the same numbers whenever asked), fresh fraction and latency over
        the last window."""
        t_start, k_start = self._start
        done = self.k
        span = max(self._last_published - t_start, 1e-9)
        out = {"steps": done, "rate_hz": (done - k_start) / span,
               "resends": self.resends, "late_ticks": self.late_ticks,
               "cycles_before_first_command": self.waiting}
        if self.steps:
            out["fresh_fraction"] = 1.0 - self.stale / self.steps
        if self._latency:
            lat = np.array(self._latency) * 1e3
            out.update(latency_p50_ms=float(np.percentile(lat, 50)),
                       latency_p99_ms=float(np.percentile(lat, 99)),
                       latency_max_ms=self.latency_max_s * 1e3)
        return out


class NodeLoad:
    """What one node costs, between snapshots: callbacks per second, steps per second, the
    process CPU time (all threads: rclpy, DDS and the node's own work; with several nodes in
    one process, theirs too) and the node's own: the thread CPU time its callbacks took."""

    def __init__(self):
        self.callbacks = 0
        self.steps = 0
        self.own_cpu = 0.0   # s, thread CPU time inside this node's callbacks
        self._first_step = self._last_step = None   # monotonic s
        self._mark = (time.monotonic(), time.process_time(), 0, 0, 0.0)

    def callback(self) -> None:
        self.callbacks += 1

    def timed(self, callback, *args):
        """Run one callback, counted and its thread CPU time added to ``own_cpu``."""
        self.callbacks += 1
        t0 = time.thread_time()
        try:
            return callback(*args)
        finally:
            self.own_cpu += time.thread_time() - t0

    def step(self) -> None:
        self._last_step = time.monotonic()
        if self._first_step is None:
            self._first_step = self._last_step
        self.steps += 1

    def snapshot(self) -> dict:
        """Rates and CPU since the last snapshot; the run's steps and their mean rate (first to
        newest step: the same whenever asked once the steps stop, e.g. in a final report just
        after a periodic one, whose own window holds no step)."""
        now, cpu, own = time.monotonic(), time.process_time(), self.own_cpu
        t0, cpu0, callbacks0, steps0, own0 = self._mark
        self._mark = (now, cpu, self.callbacks, self.steps, own)
        span = max(now - t0, 1e-9)
        steps = self.steps - steps0
        out = {"callbacks_per_s": (self.callbacks - callbacks0) / span,
               "steps_per_s": steps / span, "cpu_load": (cpu - cpu0) / span,
               "callback_cpu_load": (own - own0) / span}
        if steps:
            out["cpu_per_step_us"] = (cpu - cpu0) / steps * 1e6
        out["run_steps"] = self.steps
        if self.steps > 1:
            out["run_steps_per_s"] = (self.steps - 1) / max(self._last_step - self._first_step,
                                                            1e-9)
        return out
