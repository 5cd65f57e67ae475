"""The lockstep plant's protocol: when step 0 goes out, when a step is re-sent."""
import pytest

from tlfm_ros import contract
from tlfm_ros.graph.lockstep import Resender, StartGate, parse_nodes


def counter(counts):
    return lambda topic: counts.get(topic, 0)


def test_parse_nodes():
    assert parse_nodes("") == ()
    assert parse_nodes(" reference, mixer ,") == ("reference", "mixer")
    with pytest.raises(ValueError, match="wait_for: unknown node 'mixr'"):
        parse_nodes("reference,mixr")


def test_gate_waits_for_every_listener_then_settles():
    nodes = ("reference", "slow_controller", "fast_controller", "mixer")
    gate = StartGate(nodes, "lockstep", observer=False, settle_s=0.5)
    # the contract's wiring: both controllers read the joint states and the reference, …
    assert gate.listeners == {contract.CLOCK: 1, contract.JOINT_STATES: 2, contract.REFERENCE: 2,
                              contract.SLOW_TORQUE: 1, contract.MODAL_STATE: 1,
                              contract.FAST_TORQUE: 1}
    assert gate.announcers == {}
    have = dict(gate.listeners)
    have[contract.JOINT_STATES] = 1
    assert not gate.open(10.0, counter(have), counter({}))
    assert gate.missing(counter(have), counter({})) == [f"{contract.JOINT_STATES} (1/2 subscribers)"]
    in_rig2 = lambda t: contract.in_namespace(t, "/rig2")   # noqa: E731  (a namespaced plant)
    assert gate.missing(counter(have), counter({}), in_rig2) == [
        "/rig2/joint_states (1/2 subscribers)"]
    have[contract.JOINT_STATES] = 2
    assert not gate.open(11.0, counter(have), counter({}))    # all seen: settling starts
    assert not gate.open(11.4, counter(have), counter({}))
    assert gate.open(11.5, counter(have), counter({}))
    # once seen, a listener that drops out does not close the gate again (the re-send covers it)
    assert gate.open(12.0, counter({}), counter({}))


def test_gate_with_the_observer_and_a_recorder():
    gate = StartGate(("fast_controller", "recorder"), "lockstep", observer=True, settle_s=0.5)
    assert gate.listeners[contract.TIP_DEFLECTION] == 2          # the fast node and the recorder
    assert gate.listeners[contract.MOTOR_VOLTAGE_STAMPED] == 2
    assert contract.MODAL_STATE in gate.listeners               # recorded even if not used
    assert gate.listeners[contract.CLOCK] == 1                  # the recorder's
    assert gate.announcers == {contract.RECORDER_READY: 1}
    subs = counter(dict(gate.listeners))
    assert not gate.open(0.0, subs, counter({}))                # recorder not ready yet
    assert not gate.open(1.0, subs, counter({contract.RECORDER_READY: 1}))
    assert gate.open(1.5, subs, counter({contract.RECORDER_READY: 1}))


def test_gate_without_nodes_is_open_at_once():
    gate = StartGate((), "lockstep", observer=False, settle_s=0.5)
    assert gate.open(0.0, counter({}), counter({}))


def test_resender():
    r = Resender(1.0)
    r.sent(100.0)
    assert not r.due(100.99) and r.due(101.0)
    assert r.resend(7, 101.0) is True          # the first re-send of step 7 is said loudly
    assert not r.due(101.5)
    assert r.resend(7, 102.0) is False         # the same step again: quietly
    assert r.resend(8, 103.5) is True
    assert r.count == 3
