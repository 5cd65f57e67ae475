"""Two complete graphs in one ROS domain, side by side: `tlfm up --namespace rig_a` and
`--namespace rig_b` (each composed in one process, realtime), with different references.

Each runs at its rate and tracks its own reference, the topics of the one are not the other's
(one publisher of each command topic, nothing left under /tlfm), and each `tlfm up` reports
the health of its own plant only (/diagnostics is shared: the listener keeps its namespace's).
"""
import re
import sys
import time

import numpy as np
import pytest
import yaml

import rosgraph

convert = pytest.importorskip("tlfm_ros.ros.convert")
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.task import Future  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from tlfm_ros import contract as c  # noqa: E402
from tlfm_ros.core import params  # noqa: E402
from tlfm_ros.ros import qos  # noqa: E402

# two realtime graphs side by side (beside other work on 2 cores they miss their deadlines)
pytestmark = [pytest.mark.graph, pytest.mark.realtime]
DURATION = 6.0     # s of closed loop each
#: rad: the two references differ by these offsets and by the phase between the two reference
#: nodes' starts, so their gap over a 2 s window varies (0.13 rad rms on a joint seen with a
#: 0.3 rad offset); CROSS is the least gap that still makes "tracks its own" mean something
OFFSETS = {"rig_a": [0.0, 0.0], "rig_b": [0.5, -0.5]}
OWN, CROSS = 0.03, 0.1   # rad rms: tracking its own reference / the other's reference
SUMMARY = re.compile(r"tlfm up: realtime; (\d+) steps at ([\d.]+) Hz; fresh ([\d.]+) %")


def test_two_graphs_side_by_side_without_crosstalk(tmp_path, ros_env, procs, probe):
    rate = params.load()["loop.rate"]
    ups, states, refs = {}, {}, {}
    best_effort = QoSProfile(depth=20000, reliability=ReliabilityPolicy.BEST_EFFORT)
    for ns, offset in OFFSETS.items():
        cfg = tmp_path / f"{ns}.yaml"
        cfg.write_text(yaml.safe_dump(params.load(reference__offset=offset).to_ros()))
        states[ns], refs[ns] = [], []
        probe.node.create_subscription(JointState, c.in_namespace(c.JOINT_STATES, f"/{ns}"),
                                       states[ns].append, best_effort)
        probe.node.create_subscription(JointTrajectory, c.in_namespace(c.REFERENCE, f"/{ns}"),
                                       refs[ns].append,
                                       qos.topic_qos(c.REFERENCE, "realtime", "subscriber"))
        ups[ns] = procs.start([sys.executable, "-m", "tlfm_ros.cli", "up", "--mode", "realtime",
                               "--compose", "--namespace", ns, "--config", str(cfg),
                               "--duration", str(DURATION), "--run-dir", str(tmp_path / ns)],
                              ros_env)
    topics = set()     # every topic seen while both ran, and the most endpoints of a command
    publishers, readers = dict.fromkeys(OFFSETS, 0), dict.fromkeys(OFFSETS, 0)
    deadline = time.monotonic() + DURATION + 120
    while any(u.popen.poll() is None for u in ups.values()):
        assert time.monotonic() < deadline, {ns: u.stderr()[-2000:] for ns, u in ups.items()}
        probe.spin_until(Future(), 0.2)
        if all(len(s) > 0.5 * rate for s in states.values()):   # both running
            topics |= {t for t, _ in probe.node.get_topic_names_and_types()}
            for ns in OFFSETS:
                command = c.in_namespace(c.MOTOR_VOLTAGE_STAMPED, f"/{ns}")
                publishers[ns] = max(publishers[ns], probe.node.count_publishers(command))
                readers[ns] = max(readers[ns], probe.node.count_subscribers(command))
    lines = {}
    for ns, up in ups.items():
        assert up.popen.returncode == 0, up.stderr()[-3000:]
        found = SUMMARY.search(up.stderr())
        assert found, up.stderr()[-2000:]
        lines[ns] = found
    # the loop topics exist in both namespaces and nowhere else
    loop_topics = [t for t in c.RUN_TOPICS if t not in c.ABSOLUTE]
    for ns in OFFSETS:
        assert all(c.in_namespace(t, f"/{ns}") in topics for t in loop_topics
                   if t not in (c.MODAL_STATE, c.MOTOR_VOLTAGE)), (sorted(topics), {k: len(v) for k, v in states.items()})
    assert not [t for t in topics if t.startswith(c.NS + "/")], sorted(topics)
    assert publishers == {"rig_a": 1, "rig_b": 1} and readers == {"rig_a": 1, "rig_b": 1}
    # each tracks its own reference, not the other's
    report = []
    for ns, other in (("rig_a", "rig_b"), ("rig_b", "rig_a")):
        t = np.array([convert.stamp_ns(m.header.stamp) for m in states[ns]]) / 1e9
        t_from, t_to = t[-1] - 2.0, t[-1] - 0.1
        own, _, n = rosgraph.tracking_error(states[ns], refs[ns], t_from, t_to)
        cross, _, _ = rosgraph.tracking_error(states[ns], refs[other], t_from, t_to)
        steps, hz, fresh = int(lines[ns].group(1)), float(lines[ns].group(2)), float(lines[ns].group(3))
        report.append(f"{ns}: {steps} steps at {hz:.0f} Hz, fresh {fresh:.0f} %, tracking error "
                      f"rms {(own * 1e3).round(1).tolist()} mrad (against the other's reference "
                      f"{(cross * 1e3).round(0).tolist()})")
        # ten loop processes on two cores: the plants keep real time (late ticks integrate
        # every period), the mean rate dips under load (seen: 931-953 Hz idle, 799-866 Hz at load 5-7)
        assert hz > 0.7 * rate and steps >= 0.98 * DURATION * rate
        # the rate is the plant's own count (above); the best-effort probe only needs enough
        # of the states to judge the tracking
        assert own.max() < OWN and cross.min() > CROSS and n > 0.1 * rate, report[-1]
    print("\ntwo graphs in one domain: " + "; ".join(report))
