"""The graph tests' harness (test/rosgraph.py): pytest-xdist workers never share a ROS domain."""
import rosgraph


def domains_of(monkeypatch, worker: int, workers: int, count: int, draws: int = 300) -> set:
    monkeypatch.setenv("PYTEST_XDIST_WORKER", f"gw{worker}")
    monkeypatch.setenv("PYTEST_XDIST_WORKER_COUNT", str(workers))
    seen = set()
    for _ in range(draws):
        got = rosgraph.fresh_domains(count)
        assert got == list(range(got[0], got[0] + count))   # consecutive
        seen.update(got)
    return seen


def test_two_workers_draw_from_disjoint_shares_of_the_valid_domains(monkeypatch):
    first, second = (domains_of(monkeypatch, w, 2, count=6) for w in (0, 1))
    assert not first & second
    assert first | second <= set(rosgraph.DOMAINS)
    assert max(first) < min(second)


def test_alone_a_process_draws_from_every_valid_domain(monkeypatch):
    monkeypatch.delenv("PYTEST_XDIST_WORKER", raising=False)
    monkeypatch.delenv("PYTEST_XDIST_WORKER_COUNT", raising=False)
    seen = set()
    for _ in range(2000):
        seen.update(rosgraph.fresh_domains())
    assert seen <= set(rosgraph.DOMAINS) and len(seen) > 0.9 * len(rosgraph.DOMAINS)
