"""LoopHealth: fresh cycles, latency, rate, from what the plant publishes and receives."""
import pytest

from tlfm_ros.graph import loop_health
from tlfm_ros.graph.loop_health import LoopHealth


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


@pytest.fixture
def clock(monkeypatch):
    c = FakeClock()
    monkeypatch.setattr(loop_health.time, "monotonic", c)
    return c


def test_fresh_when_the_held_command_is_at_most_one_cycle_old(clock):
    """As the realtime plant calls it: tick (about to step from state i - 1), publish state i;
    only every third state gets its command back, 0.4 ms after it went out."""
    h = LoopHealth(1e-3)
    h.published(0, 0)
    h.command(0)
    for i in range(1, 10):
        clock.t = i * 1e-3
        h.tick()
        h.published(i * 1000, i)
        if i % 3 == 0:
            clock.t += 0.4e-3
            h.command(i * 1000)
    s = h.snapshot()
    # stepping from state i - 1 with the command of the newest multiple of 3 at or below it:
    # stale (two cycles old) for i - 1 = 2, 5, 8
    assert s["stale_cycles"] == 3
    assert s["fresh_fraction"] == pytest.approx(6 / 9)
    assert s["latency_p50_ms"] == pytest.approx(0.4)
    assert s["latency_p99_ms"] == pytest.approx(0.4)


def test_unknown_source_stamps_are_ignored(clock):
    h = LoopHealth(1e-3)
    h.published(0, 0)
    h.command(12345)                   # not a state it published
    assert "latency_p50_ms" not in h.snapshot()


def test_rate_between_snapshots(clock):
    h = LoopHealth(1e-3)
    h.snapshot()
    for k in range(500):
        h.published(k, k)
    clock.t = 0.5
    s = h.snapshot()
    assert s["rate_hz"] == pytest.approx(998.0)      # steps 0..499 done = k 499 in 0.5 s
    assert s["realtime_factor"] == pytest.approx(0.998)


def test_a_nodes_run_rate_survives_a_last_window_without_steps(clock):
    """The final report of a node that stopped stepping (its controllers stopped first) comes
    just after a periodic one: its window holds no step, the run's mean rate is unchanged. The
    no-plant closing line quotes the run's (CI saw "mixer answering 0 states/s" after 2437)."""
    from tlfm_ros.ros.health_listener import summary_line

    load = loop_health.NodeLoad()
    for k in range(2001):   # 2000 steps apart over 2 s
        clock.t = 1.0 + k * 1e-3
        load.step()
    first = load.snapshot()
    clock.t += 0.002
    last = load.snapshot()
    assert first["run_steps_per_s"] == pytest.approx(1000.0) and first["run_steps"] == 2001
    assert last["steps_per_s"] == 0.0 and last["run_steps_per_s"] == first["run_steps_per_s"]
    line = summary_line("realtime", {"mixer: loop": last})
    assert line == "tlfm up: realtime; no plant (a driver in its place?): mixer answering 1000 states/s"
