"""The lockstep plant's protocol, without ROS: when to send step 0, when to re-send a step.

In lockstep the plant publishes state k and steps only when the command computed from state k
arrives. Two things decide its timing, both pure functions of what it can observe:

* :class:`StartGate` — step 0 goes out once the graph shows every listener the named nodes
  bring (from the contract's topology), the recorder's ready signal if a recorder is among
  them, and a settle time more, so that no node (a recorder above all, which cannot ask for a
  re-send) misses the first steps.
* :class:`Resender` — state k is re-sent when its command has not come within the timeout
  (a node restarted or a sample was lost); the first re-send of a step is said loudly.
"""
from __future__ import annotations

from typing import Callable

from tlfm_ros import contract


def parse_nodes(text: str) -> tuple[str, ...]:
    """Node names from a comma-separated list ("reference,mixer"), checked against the graph."""
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    known = (*contract.LOOP_NODES, contract.RECORDER)
    for name in names:
        if name not in known:
            raise ValueError(f"wait_for: unknown node {name!r} (one of {', '.join(known)})")
    return names


class StartGate:
    """Decides when a lockstep plant may publish step 0 (or a realtime plant start its clock).

    ``nodes``: the nodes that must be listening (loop nodes and/or the recorder);
    ``settle_s``: how long after they all appeared step 0 waits (s); ``observer``, ``reads``:
    what the fast_controller reads (:func:`tlfm_ros.contract.graph`). With no nodes the
    gate is open at once.
    """

    def __init__(self, nodes, mode: str, observer: bool, settle_s: float,
                 reads=contract.MODAL_ONLY):
        nodes = tuple(nodes)
        self.listeners = contract.loop_listeners(nodes, mode, observer, reads)
        # the recorder's ready signal needs every recorded topic, /clock too: lockstep only
        self.announcers = ({contract.RECORDER_READY: 1}
                           if contract.RECORDER in nodes and mode == "lockstep" else {})
        self.settle_s = settle_s if nodes else 0.0
        self.ready_at: float | None = None

    def open(self, now: float, subscribers: Callable[[str], int],
             publishers: Callable[[str], int]) -> bool:
        """True once every listener and announcer has been seen and ``settle_s`` has passed.

        ``subscribers(topic)`` / ``publishers(topic)`` count what the graph shows now.
        """
        if self.ready_at is None:
            if (any(subscribers(t) < n for t, n in self.listeners.items())
                    or any(publishers(t) < n for t, n in self.announcers.items())):
                return False
            self.ready_at = now
        return now - self.ready_at >= self.settle_s

    def missing(self, subscribers, publishers, name=str) -> list[str]:
        """What is still not seen, as 'topic (have/want)' (for a log line); ``name`` gives a
        contract topic's name as the node sees it (in its namespace)."""
        out = [f"{name(t)} ({subscribers(t)}/{n} subscribers)"
               for t, n in self.listeners.items() if subscribers(t) < n]
        return out + [f"{name(t)} ({publishers(t)}/{n} publishers)"
                      for t, n in self.announcers.items() if publishers(t) < n]


class Resender:
    """Re-send timing of the lockstep plant: state k again after ``timeout_s`` without command k."""

    def __init__(self, timeout_s: float):
        self.timeout_s = timeout_s
        self.sent_at = 0.0
        self.resent_step: int | None = None
        self.count = 0

    def sent(self, now: float) -> None:
        """State k (new or re-sent) went out at ``now`` (monotonic s)."""
        self.sent_at = now

    def due(self, now: float) -> bool:
        """Whether the present state has waited longer than the timeout for its command."""
        return now - self.sent_at >= self.timeout_s

    def resend(self, k: int, now: float) -> bool:
        """Count a re-send of step k; True when it is the first re-send of that step."""
        self.count += 1
        self.sent(now)
        first = k != self.resent_step
        self.resent_step = k
        return first
