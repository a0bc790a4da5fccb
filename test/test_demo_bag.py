"""The demo's bag: read by the independent rosbags library with zero loss, and analysed."""
import os
from pathlib import Path

import pytest
from conftest import ros_env, sim_time_stamp_problems


@pytest.mark.parametrize("which", ["folder", "mcap"])
def test_rosbags_reads_every_message_of_the_demo_bag(demo_run, which):
    from rosbags.highlevel import AnyReader

    bag = Path(demo_run["bag"])
    paths = [bag] if which == "folder" else [next(bag.glob("*.mcap"))]
    with AnyReader(paths) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        counts = {}
        for conn, _t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)              # every message deserialises
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    assert types["/joint_states"] == "sensor_msgs/msg/JointState"
    assert types["/biped/gait_plan"] == "biped_msgs/msg/GaitPlan"
    assert types["/biped/walker_state"] == "biped_msgs/msg/WalkerState"
    sent = demo_run["messages_per_topic"]
    assert set(sent) <= set(counts)
    for topic, n in sent.items():
        assert counts[topic] == n, (topic, counts[topic], n)   # zero loss at 1 kHz


def test_analysis_of_the_demo_bag(demo_run):
    a = demo_run["analysis"]
    assert a["steps"] == demo_run["steps_walked"]
    names = {Path(f).name for f in a["figures"]}
    assert {"joint_tracking.png", "tracking_error.png", "torques.png", "stick_figure.png",
            "paths.png", "steps.png"} <= names
    for f in a["figures"]:
        assert Path(f).stat().st_size > 5000
    assert (Path(a["dir"]) / "report.md").exists() and (Path(a["dir"]) / "report.json").exists()


def test_torque_accounting_of_the_demo(demo_run):
    """Issue 15 item 3 over ROS: every walker state carries the demand before the clip and the
    step's saturated periods; the summary (``--json``) has per step the controller's peak
    demand and saturated periods and the plant's saturated substeps, one entry a step; the
    analysis has the peak demand per step. The default (ideal) plan in the exact engine:
    within the limit, nothing saturated."""
    import json

    import numpy as np
    from rosbags.highlevel import AnyReader

    r = demo_run
    n, limit = r["steps_walked"], r["effort_limit_nm"]
    assert len(r["peak_demand_nm"]) == len(r["saturated_periods"]) == n
    assert len(r["saturated_substeps"]) == len(r["step_times_s"]) == n
    # measured 2026-12-24: 4.83-4.90 N m a step of the 40 N m limit
    assert 0 < max(r["peak_demand_nm"]) < limit, r["peak_demand_nm"]
    assert r["saturated_periods"] == [0] * n and r["saturated_substeps"] == [0] * n
    peaks = {}
    with AnyReader([Path(r["bag"])]) as reader:
        conns = [c for c in reader.connections if c.topic == "/biped/walker_state"]
        for conn, _t, raw in reader.messages(connections=conns):
            m = reader.deserialize(raw, conn.msgtype)
            assert len(m.demanded_effort) == 4 and m.saturated_periods == 0
            peak = float(np.max(np.abs(m.demanded_effort)))
            # below the limit nothing is clipped: the output is the demand
            if peak < limit:
                np.testing.assert_array_equal(m.output.effort, m.demanded_effort)
            peaks[m.step_index] = max(peaks.get(m.step_index, 0.0), peak)
    assert [peaks[k] for k in range(n)] == r["peak_demand_nm"]
    report = json.loads((Path(r["analysis"]["dir"]) / "report.json").read_text())
    td = report["torque_demand"]
    assert td["recorded"] and td["effort_limit_nm"] == limit
    assert [s["peak_demand_nm"] for s in td["steps"][:n]] == r["peak_demand_nm"]
    assert [s["saturated_periods"] for s in td["steps"][:n]] == r["saturated_periods"]


def test_biped_analyze_command_on_the_demo_bag(demo_run, tmp_path):
    import json
    import subprocess
    import sys

    out = tmp_path / "analysis"
    r = subprocess.run([sys.executable, "-m", "biped_controller.app.cli", "analyze",
                        demo_run["bag"], "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["steps"] == demo_run["steps_walked"]
    assert len(list(out.glob("*.png"))) >= 6


def test_biped_bag_recover_on_a_truncated_demo_bag(demo_run, tmp_path):
    import shutil
    import struct
    import subprocess
    import sys

    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    bag = tmp_path / "cut"
    shutil.copytree(demo_run["bag"], bag)
    mcap_file = next(bag.glob("*.mcap"))
    mcap_file.write_bytes(mcap_file.read_bytes()[: mcap_file.stat().st_size * 2 // 3])
    with open(mcap_file, "rb") as fh:                           # truncated: no summary to trust
        # the reader's own errors (EndOfFile / RecordLengthLimitExceeded: McapError), or, when
        # the cut leaves a tail that parses as a short record, its parsers' struct.error /
        # UnicodeDecodeError
        with pytest.raises((McapError, struct.error, UnicodeDecodeError)):
            list(make_reader(fh, validate_crcs=True).iter_messages())
    r = subprocess.run([sys.executable, "-m", "biped_controller.app.cli", "bag", "recover",
                        str(bag)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    saved = int(r.stdout.split("recovered ")[1].split()[0])
    total = sum(demo_run["messages_recorded"].values())
    assert 0 < saved < total
    with AnyReader([bag]) as reader:                            # the recovered bag is finished
        assert sum(1 for _ in reader.messages()) == saved


@pytest.mark.slow
def test_ctrl_c_mid_walk_finishes_the_bag(tmp_path, domain):
    """Ctrl-C in a terminal (SIGINT to the whole process group: the demo and its recorder child)
    mid-walk: exit 130, what was walked reported, the bag finished, no process left."""
    import signal
    import subprocess
    import sys

    from mcap.reader import make_reader

    bag = tmp_path / "interrupted"
    p = subprocess.Popen([sys.executable, "-m", "biped_controller.app.cli", "demo", "--steps", "20",
                          "--bag", str(bag)],
                         stdout=subprocess.PIPE, stderr=open(tmp_path / "stderr.txt", "w"),
                         text=True, start_new_session=True, env=ros_env(domain))
    out = []
    try:
        for line in p.stdout:
            out.append(line)
            if line.startswith("step   2"):
                os.killpg(p.pid, signal.SIGINT)
                break
        rest, _ = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    out.append(rest)
    text = "".join(out)
    errors = (tmp_path / "stderr.txt").read_text()
    assert p.returncode == 130, text + errors[-3000:]
    assert "Traceback" not in errors, errors[-3000:]
    assert "demo: interrupted at step" in text and "walked" in text
    assert (bag / "metadata.yaml").exists()
    with open(bag / "interrupted_0.mcap", "rb") as f:
        summary = make_reader(f, validate_crcs=True).get_summary()
    assert summary is not None and summary.statistics.message_count > 1000
    with pytest.raises(ProcessLookupError):                # the recorder child is gone too
        os.killpg(p.pid, 0)


@pytest.mark.slow
def test_biped_demo_engine_mujoco_walks_and_its_bag_is_analysed(tmp_path, domain):
    """`biped demo --engine mujoco`: the plant node walks MuJoCo's plant 20 steps, the summary
    says the step-map eigenvalue was not estimated, and `biped analyze` reads the bag.
    Measured 2026-12-24 on the 2 cores, loaded by other jobs: the test 35 s; the command
    27-28 s (its 4 s look for another graph, the 20-step walk 15-17 s, then its own analysis;
    the exact engine's command under the same load 31.5 s, its walk 20 s), `biped analyze`
    4.5 s."""
    import json
    import subprocess
    import sys

    import numpy as np

    bag, summary = tmp_path / "bag", tmp_path / "demo.json"
    r = subprocess.run([sys.executable, "-m", "biped_controller.app.cli", "demo", "--engine",
                        "mujoco", "--steps", "20", "--bag", str(bag), "--json", str(summary)],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path,
                       env=ros_env(domain))
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "step-to-step map: not estimated with engine mujoco" in r.stdout, r.stdout[-2000:]
    result = json.loads(summary.read_text())
    assert result["steps_walked"] == 20 and not result["fell"], result["fall_reason"]
    assert result["config"]["engine"] == "mujoco" and "step_map_eigenvalue" not in result
    # MuJoCo's plant walked: its steps after the first last 0.577-0.588 s (measured; the exact
    # engine's 0.598 s, to 1e-3 s), at the plan's stride (measured 0.20015-0.20019 m)
    periods = np.diff(result["step_times_s"])
    assert len(periods) == 19 and periods.max() < 0.593, periods
    np.testing.assert_allclose(np.diff(result["footholds_m"]), result["config"]["stride_m"],
                               atol=6e-4)
    # torque accounting: the controller's demand within the limit, but MuJoCo's plant applies
    # the ideal plan's impulses as a 2-timestep pulse beyond it (measured: 2 substeps a step)
    assert len(result["peak_demand_nm"]) == len(result["saturated_substeps"]) == 20
    assert max(result["peak_demand_nm"]) <= result["effort_limit_nm"]
    assert result["saturated_periods"] == [0] * 20
    assert all(k >= 1 for k in result["saturated_substeps"]), result["saturated_substeps"]
    line = f"plant substeps at the limit {sum(result['saturated_substeps'])}"
    assert "peak |tau|" in r.stdout and line in r.stdout, r.stdout[-2000:]
    out = tmp_path / "analysis"
    a = subprocess.run([sys.executable, "-m", "biped_controller.app.cli", "analyze", str(bag),
                        "--out", str(out)], capture_output=True, text=True, timeout=300,
                       cwd=tmp_path)
    assert a.returncode == 0, a.stdout + a.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["steps"] == 20 and (out / "report.md").stat().st_size > 0



def test_the_stamp_check_flags_wall_time_zero_off_grid_and_backward_stamps(tmp_path):
    """The checker below, on a bag written by hand: a stamp late by 10 ms on its topic (a
    reliable sample repaired while /clock went on: CI saw such a burst) passes; wall time, 0
    once the clock has moved, a time the clock never took and a stamp going back are flagged."""
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import PointStamped
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Header

    from biped_controller.bags.writer import BagWriter

    def t(ns):
        return Time(sec=ns // 10**9, nanosec=ns % 10**9)
    ms = 10**6
    with BagWriter(tmp_path / "bag") as w:
        clock = w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        state = w.add_topic("/state", "geometry_msgs/msg/PointStamped")
        log = 0
        for k in range(1, 201):                         # the clock at 1 kHz up to 0.2 s
            log += 1
            w.write(clock, log, serialize_message(Clock(clock=t(k * ms))))
        for stamp in (189 * ms, 190 * ms, 1_766_000_000 * 10**9, 0, 191 * ms + 500, 191 * ms,
                      150 * ms):
            log += 1
            w.write(state, log, serialize_message(PointStamped(header=Header(stamp=t(stamp)))))
    wrong, checked = sim_time_stamp_problems(tmp_path / "bag")
    assert checked == {"/state": 7}
    assert [round(s * 1e3, 4) for _, s, _ in wrong] == [1_766_000_000_000, 0, 191.0005, 150.0]


def test_every_stamp_of_the_demo_bag_is_sim_time(demo_run):
    """One time base (issue 11): every header stamp the nodes write is a time /clock took,
    within DELIVERY_SKEW_S of the last /clock before it in the bag, never goes back on its
    topic and is never 0 once /clock has moved on from 0 (an unset stamp); the planner's plans
    and markers included (they were wall time)."""
    wrong, checked = sim_time_stamp_problems(demo_run["bag"])
    assert wrong == [], wrong[:5]
    # the state, the commands, the controller's view and the planner's markers were checked
    assert {"/joint_states", "/biped/contact", "/biped/imu", "/biped/command",
            "/biped/walker_state", "/biped/markers"} <= set(checked), checked


def test_log_times_of_the_demo_bag_are_sim_time_and_never_go_back(demo_run):
    """Log time as `ros2 bag record --use-sim-time` writes it (issue 12): the recorder's node
    clock, on the walk's /clock. In file order no message is logged before the one ahead of it
    (what `mcap doctor --strict-message-order` checks; 21-24 % of a demo bag's messages did,
    with receive times), and the log times span the walk's sim time, not the wall clock."""
    from mcap.reader import make_reader

    times = []
    for path in sorted(Path(demo_run["bag"]).glob("*.mcap")):
        with open(path, "rb") as f:
            times += [m.log_time for _, _, m in make_reader(f).iter_messages(
                log_time_order=False)]
    assert len(times) > 1000, len(times)
    back = [(i, a, b) for i, (a, b) in enumerate(zip(times[:-1], times[1:], strict=True)) if b < a]
    assert back == [], (len(back), back[:5])
    end_s = demo_run["sim_time_s"]
    # what came before the first /clock is logged at 0 (as rosbag2 does: 27 messages, the
    # latched ones and start-up logs); nothing after the walk's end (1 us: float rounding)
    assert 0 <= times[0] and times[-1] <= end_s * 1e9 + 1e3, (times[0], times[-1], end_s)
    # the last messages are logged at the walk's end (measured: 0.0 ms before it, two runs;
    # receive times were ~1.8e9 s)
    assert times[-1] >= (end_s - 0.05) * 1e9, (times[-1] / 1e9, end_s)


def test_the_controller_gets_one_plant_state_per_tick_and_observers_see_the_same(demo_run):
    """Issue 13: one PlantState per control tick is the controller's input (it answers every
    one: a command of each stamp); /joint_states and /biped/contact (every period by default)
    carry the stamps and values of the plant state of their stamp."""
    from rosbags.highlevel import AnyReader

    by_stamp = {"/biped/plant_state": {}, "/joint_states": {}, "/biped/contact": {},
                "/biped/command": {}}
    with AnyReader([Path(demo_run["bag"])]) as reader:
        conns = [c for c in reader.connections if c.topic in by_stamp]
        for conn, _t, raw in reader.messages(connections=conns):
            m = reader.deserialize(raw, conn.msgtype)
            stamp = (m.header.stamp.sec, m.header.stamp.nanosec)
            by_stamp[conn.topic].setdefault(stamp, []).append(m)
    states = by_stamp["/biped/plant_state"]
    sent = demo_run["messages_per_topic"]
    assert len(states) == sent["/biped/plant_state"] == sent["/biped/command"]  # one each
    assert set(by_stamp["/biped/command"]) == set(states)             # every state answered
    for topic in ("/joint_states", "/biped/contact"):
        assert set(by_stamp[topic]) == set(states), topic             # every period
    for stamp, (state,) in states.items():
        (js,), (contact,) = by_stamp["/joint_states"][stamp], by_stamp["/biped/contact"][stamp]
        assert list(js.name) == list(state.joint_state.name)
        for field in ("position", "velocity", "effort"):
            assert list(getattr(js, field)) == list(getattr(state.joint_state, field)), field
        for field in ("stance_leg", "step_index", "stance_foot_x_m", "fallen"):
            assert getattr(contact, field) == getattr(state.contact, field), field
