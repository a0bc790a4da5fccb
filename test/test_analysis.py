"""The run analysis (``biped_controller.analysis.analyze_bag``) on bags written here.

Until the bag recorder exists, the fixture writes rosbag2 folders itself: the closed loop
without ROS (Plant + WalkingController on the plan of ``plan_gait()``) produces the messages
the demo's nodes publish (real biped_msgs / sensor_msgs objects, stamped with sim time,
serialized with ``rclpy.serialization``), written with mcap's Writer under ``ros2msg``
schemas built from the installed .msg files, plus a rosbag2 metadata.yaml. Like the plant
node, the run starts with ``/robot_description`` (the robot's ``biped_urdf``, or a URDF
robot's own text with its joint names and signs on ``/joint_states`` and the commands).
"""
from __future__ import annotations

import json
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from biped_controller.analysis import FIGURES, analyze_bag, summary_lines

SHARE = Path(sys.prefix) / "share"
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string", "wstring"}
STEPS = 6


# ----------------------------------------------------------------------------- bag writing
def _msg_path(pkg: str, name: str) -> Path:
    return SHARE / pkg / "msg" / f"{name}.msg"


def _deps(pkg: str, name: str) -> list[tuple[str, str]]:
    """Message types a .msg file uses, in order (pkg, name)."""
    out = []
    for line in _msg_path(pkg, name).read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        ftype = re.sub(r"\[.*\]$", "", line.split()[0])
        base = re.sub(r"<=\d+$", "", ftype)
        if base in PRIMITIVES:
            continue
        out.append(tuple(base.split("/")) if "/" in base else (pkg, base))
    return out


def ros2msg_schema(type_name: str) -> str:
    """The concatenated ros2msg definition rosbag2 stores (main text, then each dependency)."""
    pkg, _, name = type_name.split("/")
    text = _msg_path(pkg, name).read_text()
    seen, order, stack = set(), [], list(reversed(_deps(pkg, name)))
    while stack:
        dep = stack.pop()
        if dep in seen:
            continue
        seen.add(dep)
        order.append(dep)
        stack.extend(reversed(_deps(*dep)))
    for p, n in order:
        text += "\n" + "=" * 80 + f"\nMSG: {p}/{n}\n" + _msg_path(p, n).read_text()
    return text


def write_bag(folder: Path, records, skip=(), compression: str = "zstd",
              schemas=None) -> Path:
    """A rosbag2 folder (metadata.yaml + <folder>_0.mcap) of (topic, type_name, msg, t_ns),
    written in the order given, in chunks of 1 MiB (mcap's default) with CRCs. ``schemas``:
    {type_name: ros2msg text} instead of the installed definitions (an older message)."""
    from mcap.writer import CompressionType, Writer
    from rclpy.serialization import serialize_message

    schemas_given = schemas
    folder.mkdir(parents=True)
    mcap_path = folder / f"{folder.name}_0.mcap"
    counts, types = {}, {}
    with open(mcap_path, "wb") as fh:
        w = Writer(fh, compression=CompressionType[compression.upper()])
        w.start(profile="ros2", library="test_analysis")
        schemas, channels = {}, {}
        for topic, type_name, msg, t_ns in records:
            if topic in skip:
                continue
            if type_name not in schemas:
                text = (schemas_given or {}).get(type_name) or ros2msg_schema(type_name)
                schemas[type_name] = w.register_schema(type_name, "ros2msg", text.encode())
            if topic not in channels:
                channels[topic] = w.register_channel(topic, "cdr", schemas[type_name])
            w.add_message(channels[topic], log_time=t_ns, publish_time=t_ns,
                          data=serialize_message(msg))
            counts[topic] = counts.get(topic, 0) + 1
            types[topic] = type_name
        w.finish()
    times = [r[3] for r in records if r[0] not in skip]
    topics = "".join(
        f"    - topic_metadata:\n        name: {t}\n        type: {types[t]}\n"
        f"        serialization_format: cdr\n"
        f"        offered_qos_profiles: []\n        type_description_hash: ''\n"
        f"      message_count: {n}\n"
        for t, n in counts.items())
    (folder / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n"
        f"  duration:\n    nanoseconds: {max(times) - min(times)}\n"
        f"  starting_time:\n    nanoseconds_since_epoch: {min(times)}\n"
        f"  message_count: {sum(counts.values())}\n  topics_with_message_count:\n{topics}"
        "  compression_format: ''\n  compression_mode: ''\n"
        f"  relative_file_paths:\n    - {mcap_path.name}\n"
        f"  files:\n    - path: {mcap_path.name}\n"
        f"      starting_time:\n        nanoseconds_since_epoch: {min(times)}\n"
        f"      duration:\n        nanoseconds: {max(times) - min(times)}\n"
        f"      message_count: {sum(counts.values())}\n"
        "  custom_data: ~\n  ros_distro: jazzy\n")
    return folder


# ----------------------------------------------------------------------------- the run
def simulate(plan, steps: int, plant_config=None, description=None, names=None, signs=None):
    """The closed loop without ROS, producing the messages of the demo's nodes in lockstep:
    /robot_description (``description``; default: ``biped_urdf`` of the plan's robot), then
    the plant's state at t (clock, joint_states, imu, contact), the controller's answer stamped
    t (command, walker_state: with the demanded torques and the step's saturated periods, as
    controller_node), then one control period. The joint states and commands name
    the physical joints ``names`` (PHYSICAL_JOINTS order; default: PHYSICAL_JOINTS) with the
    values multiplied by ``signs`` (default: +1 each), as a URDF robot's plant and controller
    send them. Returns (records, plant)."""
    from biped_msgs.msg import ContactState, JointCommand, WalkerState
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import String

    from biped_controller.app.closed_loop import start_state
    from biped_controller.control.config import ControllerConfig
    from biped_controller.control.law import WalkingController
    from biped_controller.sim import sensors
    from biped_controller.sim.config import PlantConfig
    from biped_controller.sim.exact_engine import ExactPlant
    from biped_planner.model.joints import (
        ACTUATED_JOINTS,
        PHYSICAL_JOINTS,
        chain_effort_to_physical,
    )
    from biped_planner.model.urdf import biped_urdf
    from biped_planner.ros.messages import plan_to_msg

    act = [PHYSICAL_JOINTS.index(n) for n in ("left_hip", "left_knee", "right_hip", "right_knee")]
    names = list(names or PHYSICAL_JOINTS)
    signs = np.array(signs or [1] * 6, float)

    def stamp(t):
        ns = int(round(t * 1e9))
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), ns

    def phys4(u4, leg):                   # on the wire: the actuated joints' signs
        u6 = chain_effort_to_physical(np.concatenate([[0.0], u4]), leg)
        return [float(x) for x in (signs * u6)[act]]

    model = plan.evaluator().model
    plant = ExactPlant(plant_config or PlantConfig())
    ctl = WalkingController(model, plan, ControllerConfig.for_robot(model.params))
    q0, qd0 = start_state(plan)
    plant.reset(q0, qd0, "left")
    ctl.start_step(0.0, plant.q, plant.qd, 0)
    text = biped_urdf(model.params) if description is None else description
    recs = [("/biped/gait_plan", "biped_msgs/msg/GaitPlan", plan_to_msg(plan, stamp=Time()), 0),
            ("/robot_description", "std_msgs/msg/String", String(data=text), 0)]
    step, saturated = 0, 0              # the step's control periods beyond the effort limit
    while True:
        st, ns = stamp(plant.t)
        recs.append(("/clock", "rosgraph_msgs/msg/Clock", Clock(clock=st), ns))
        _, pos, vel, eff = sensors.physical_joint_state(plant.sensor_state())
        js = JointState(name=names, position=(signs * pos).tolist(),
                        velocity=(signs * vel).tolist(), effort=(signs * eff).tolist())
        js.header.stamp = st
        recs.append(("/joint_states", "sensor_msgs/msg/JointState", js, ns))
        imu = Imu()
        imu.header.stamp, imu.header.frame_id = st, "torso"
        pitch = float(plant.q[:3].sum())
        imu.orientation.w, imu.orientation.y = math.cos(pitch / 2), math.sin(pitch / 2)
        recs.append(("/biped/imu", "sensor_msgs/msg/Imu", imu, ns))
        c = sensors.contact_state(plant.sensor_state())
        cs = ContactState(stance_leg=plant.stance_leg, left_in_contact=c["left"],
                          right_in_contact=c["right"], step_index=plant.step_index,
                          ground_force=[float(x) for x in c["ground_force_n"]],
                          stance_foot_x_m=float(plant.stance_foot_x), fallen=plant.fallen,
                          fall_reason=plant.fall_reason)
        cs.header.stamp = st
        recs.append(("/biped/contact", "biped_msgs/msg/ContactState", cs, ns))
        # the controller's answer (as controller_node.control)
        if plant.step_index != step:
            step, saturated = plant.step_index, 0
            ctl.start_step(plant.t, plant.q, plant.qd, step)
        leg = plant.stance_leg
        ws = WalkerState(joint_names=list(ACTUATED_JOINTS), step_index=step, stance_leg=leg,
                         stride_m=float(plan.spec.stride_m), period_s=float(plan.period_s),
                         fallen=plant.fallen)
        ws.header.stamp = st
        ws.feedback.positions = plant.q[1:5].tolist()
        ws.feedback.velocities = plant.qd[1:5].tolist()
        if plant.fallen:
            u, du = ctl.safe_output(plant.qd), np.zeros(4)
            demand = u
            ws.mode, ws.reason = "stopped", f"robot fell: {plant.fall_reason}"
        else:
            o = ctl.compute(plant.t, plant.q, plant.qd)
            u, du, demand = o.u, o.du_switch, o.demand
            ws.mode = "walking"
            ws.reference.positions, ws.error.positions = o.reference.tolist(), o.error.tolist()
            ws.error.velocities, ws.phase = o.error_rate.tolist(), float(o.phase)
        ws.output.effort = [float(x) for x in u]
        saturated += bool(np.max(np.abs(demand)) > model.effort_limit)
        ws.demanded_effort, ws.saturated_periods = [float(x) for x in demand], saturated
        cmd = JointCommand(joint_names=[names[i] for i in act],
                           effort=phys4(u, leg), switch_impulse=phys4(du, leg), step_index=step)
        cmd.header.stamp = st
        recs.append(("/biped/command", "biped_msgs/msg/JointCommand", cmd, ns))
        recs.append(("/biped/walker_state", "biped_msgs/msg/WalkerState", ws, ns))
        if plant.fallen or plant.step_index >= steps or plant.t > 3 * plan.period_s * (steps + 1):
            return recs, plant
        plant.advance(u, du, 1e-3)


@pytest.fixture(scope="module")
def run():
    from biped_planner.planner import plan_gait

    plan = plan_gait()
    assert plan.success, plan.message
    recs, plant = simulate(plan, STEPS)
    assert plant.step_index == STEPS and not plant.fallen
    return plan, recs, plant


@pytest.fixture(scope="module")
def report(run, tmp_path_factory):
    plan, recs, _ = run
    base = tmp_path_factory.mktemp("analysis")
    bag = write_bag(base / "walk", recs)
    return analyze_bag(bag, base / "out"), base / "out"


# ----------------------------------------------------------------------------- tests
def test_every_figure_and_the_reports_are_written(report):
    rep, out = report
    assert rep["problems"] == [] and rep["missing_topics"] == [], \
        (rep["problems"], rep["missing_topics"])
    assert sorted(Path(f).name for f in rep["figures"]) == sorted(FIGURES)
    for f in rep["figures"]:
        assert Path(f).stat().st_size > 10_000, f
    assert rep["skipped_figures"] == {}
    assert json.loads((out / "report.json").read_text()) == rep
    md = (out / "report.md").read_text()
    assert "Steps walked: **6**" in md and "No fall." in md


def test_steps_strides_and_tracking(run, report):
    plan, _, plant = run
    rep, _ = report
    assert rep["steps"] == STEPS == plant.step_index and rep["fell"] is False
    strikes = [e for e in plant.events if e.kind == "heel_strike"]
    # the step time is the strike itself (the plant ends the control period there)
    events = rep["step_events"]
    np.testing.assert_allclose([e["time_s"] for e in events], [e.time_s for e in strikes],
                               atol=1e-9)
    # measured (2026-12-15): strides within 1.9e-7 m of the plan's; durations within 1.75 ms (a
    # step's time is the first state stamped after the strike: 1 ms quantisation)
    np.testing.assert_allclose([e["stride_m"] for e in events], plan.spec.stride_m, atol=6e-7)
    np.testing.assert_allclose([e["duration_s"] for e in events], plan.period_s, atol=5e-3)
    rms = rep["tracking"]["rms_error_rad"]
    assert set(rms) == {"stance_knee", "stance_hip", "swing_hip", "swing_knee"}
    # measured 0.0038-0.0053 deg
    assert all(math.isfinite(v) and v < math.radians(0.016) for v in rms.values()), rms


def test_costs_against_the_plan(run, report):
    plan, _, _ = run
    rep, out = report
    c, e = rep["costs"], rep["energy"]
    assert c["complete_steps"] == STEPS and "/biped/command" in c["effort_source"]
    assert c["plan_J_L"] == pytest.approx(plan.cost_continuous)
    # measured: J_L per step +0.5 % above the plan's on average, at most +1.09 % (one step);
    # J_H per switch -1.03 %
    assert c["J_L_per_step_mean"] == pytest.approx(plan.cost_continuous, rel=0.015), \
        c["J_L_per_step"]
    for jl in c["J_L_per_step"]:
        assert jl == pytest.approx(plan.cost_continuous, rel=0.033)
    # the controller's invariant impulses are the plan's on the orbit (to 5.6e-3 N m s, measured:
    # the command in force was computed up to one period before the strike)
    assert c["impulse_weight"] == plan.spec.impulse_weight
    assert len(c["J_H_per_switch"]) == STEPS
    assert c["J_H_per_switch_mean"] == pytest.approx(plan.cost_impulse, rel=0.031)
    assert c["max_abs_impulse_minus_plan_nms"] < 0.01
    # positive work and COT: measured 4.495 J per step and COT 0.1909 (the plan's 4.495 J, 0.1909)
    assert len(e["positive_work_per_step_j"]) == STEPS
    assert 0 < e["cost_of_transport"] < 1
    # measured: the walk's COT 1.4e-4 above the plan's, its distance 1.1e-6 m off
    assert e["cost_of_transport"] == pytest.approx(e["plan_cost_of_transport"], rel=4.5e-4)
    assert e["distance_m"] == pytest.approx(STEPS * plan.spec.stride_m, abs=3.3e-6)
    # the plan's zero dynamics, evaluated from the bag's GaitPlan (0.5177 for the default gait)
    assert rep["plans"][-1]["zero_dynamics_eigenvalue"] == pytest.approx(
        plan.zero_dynamics_eigenvalue(), abs=1e-9)
    assert "(σ⁺/σ⁻)²" in (out / "report.md").read_text()


def test_torque_demand_per_step(run, report):
    """Per step of the walker states (issue 15 item 3): the peak |demanded torque| before the
    clip, the controller's saturated periods and the sent torques, against the effort limit;
    in report.json, report.md and the terminal summary."""
    plan, recs, _ = run
    rep, out = report
    td = rep["torque_demand"]
    limit = plan.evaluator().model.effort_limit
    assert td["recorded"] is True and td["effort_limit_nm"] == limit
    peaks = {}                          # of the messages themselves, per step
    for topic, _, m, _ in recs:
        if topic == "/biped/walker_state":
            peaks[m.step_index] = max(peaks.get(m.step_index, 0.0),
                                      *(abs(x) for x in m.demanded_effort))
    steps = td["steps"]
    assert [s["step_index"] for s in steps] == sorted(peaks) == list(range(STEPS + 1))
    # the last step is the answer to the plant's last state alone
    assert [s["complete"] for s in steps] == [True] * STEPS + [False]
    assert steps[-1]["samples"] == 1
    assert [s["peak_demand_nm"] for s in steps] == [peaks[k] for k in range(STEPS + 1)]
    # measured 2026-12-24: 4.83-4.90 N m a whole step, 0.2-1.6 % above the plan's peak
    # torque (4.82 N m), of the 40 N m limit
    for s in steps[:-1]:
        assert s["peak_demand_nm"] == pytest.approx(plan.peak_demand_nm(), rel=0.05), steps
    assert td["max_peak_demand_nm"] == max(peaks.values()) < limit
    assert td["total_saturated_periods"] == 0
    assert all(s["saturated_periods"] == 0 == s["periods_over_limit"] for s in steps), steps
    for s in steps:                     # below the limit nothing is clipped
        assert s["peak_output_nm"] == pytest.approx(s["peak_demand_nm"], abs=1e-12)
    md = (out / "report.md").read_text()
    assert "## Torque demand per step" in md and "not recorded" not in md
    assert f"| 0 | yes | {steps[0]['samples']} | {steps[0]['peak_demand_nm']:.4g} | 0 | 0 |" in md
    line = next(x for x in summary_lines(rep) if x.startswith("torque demand"))
    assert line.startswith(f"torque demand: peak {td['max_peak_demand_nm']:.3g} N m") \
        and "0 saturated" in line, line


@pytest.mark.parametrize("how", ["old schema", "empty field"])
def test_a_bag_from_before_demanded_effort_is_analysed(run, report, tmp_path, how):
    """A walker state without demanded_effort: a bag recorded before the field existed (its
    schema has neither new field: the messages here carry them as trailing bytes, which its
    decoder leaves unread, as the old ones ended there) or with the field empty. The bag is
    analysed; the demand and the saturated periods are "not recorded", the sent torques are."""
    import copy

    _, recs, _ = run
    text = ros2msg_schema("biped_msgs/msg/WalkerState")
    old = "\n".join(line for line in text.splitlines()
                    if not line.startswith(("float64[] demanded_effort",
                                            "uint32 saturated_periods")))
    assert len(old.splitlines()) == len(text.splitlines()) - 2
    schemas = None
    if how == "old schema":
        schemas = {"biped_msgs/msg/WalkerState": old}
    else:
        recs = [(topic, kind, copy.deepcopy(m), t) if topic == "/biped/walker_state"
                else (topic, kind, m, t) for topic, kind, m, t in recs]
        for topic, _, m, _ in recs:
            if topic == "/biped/walker_state":
                m.demanded_effort, m.saturated_periods = [], 0
    rep = analyze_bag(write_bag(tmp_path / "old", recs, schemas=schemas), tmp_path / "out")
    full = report[0]
    assert rep["problems"] == [] and rep["tracking"] == full["tracking"]
    assert sorted(Path(f).name for f in rep["figures"]) == sorted(FIGURES)
    td = rep["torque_demand"]
    assert td["recorded"] is False and td["max_peak_demand_nm"] is None
    assert td["total_saturated_periods"] is None
    for s in td["steps"]:
        assert s["peak_demand_nm"] is s["saturated_periods"] is s["periods_over_limit"] is None
    assert ([s["peak_output_nm"] for s in td["steps"]]
            == [s["peak_output_nm"] for s in full["torque_demand"]["steps"]])
    assert any("no demanded_effort" in n for n in rep["notes"]), rep["notes"]
    md = (tmp_path / "out" / "report.md").read_text()
    assert "| 0 | yes |" in md and "| not recorded | not recorded | not recorded |" in md
    assert any(x.startswith("torque demand: not recorded") for x in summary_lines(rep))


def test_bag_without_walker_state_says_what_is_missing(run, tmp_path):
    _, recs, _ = run
    bag = write_bag(tmp_path / "no_walker", recs, skip={"/biped/walker_state"})
    rep = analyze_bag(bag / "no_walker_0.mcap", tmp_path / "out")     # the .mcap file itself
    assert rep["missing_topics"] == ["/biped/walker_state"]
    assert set(rep["skipped_figures"]) == {"joint_tracking.png", "tracking_error.png"}
    assert all("/biped/walker_state" in why for why in rep["skipped_figures"].values())
    assert rep["tracking"] is None and rep["steps"] == STEPS
    # torques fall back on the commands; energy and J_L still come from commands x joint rates
    assert (tmp_path / "out" / "torques.png").exists() and rep["costs"]["J_L_per_step_mean"] > 0
    md = (tmp_path / "out" / "report.md").read_text()
    assert "**Missing:** `/biped/walker_state`" in md
    assert "joint_tracking.png: **skipped**, missing /biped/walker_state" in md


def test_efforts_from_walker_state_without_commands(run, report, tmp_path):
    _, recs, _ = run
    bag = write_bag(tmp_path / "walker_only", recs, skip={"/biped/command", "/joint_states"})
    rep = analyze_bag(bag, tmp_path / "out")
    assert set(rep["missing_topics"]) == {"/biped/command", "/joint_states"}
    assert set(rep["skipped_figures"]) == {"stick_figure.png", "paths.png"}
    c = rep["costs"]
    assert c["effort_source"].startswith("/biped/walker_state output.effort")
    # the same efforts and rates, through the other topic
    full = report[0]
    assert c["J_L_per_step_mean"] == pytest.approx(full["costs"]["J_L_per_step_mean"], rel=1e-9)
    assert rep["energy"]["cost_of_transport"] == pytest.approx(full["energy"]["cost_of_transport"],
                                                               rel=1e-9)
    assert "J_H_per_switch" not in c and "J_H: skipped (no /biped/command)" in rep["notes"]


def test_a_fall_is_reported(run, tmp_path):
    from biped_controller.sim.config import PlantConfig

    plan = run[0]
    recs, plant = simulate(plan, STEPS, PlantConfig(push_impulse_ns=3.0, push_time_s=0.9))
    assert plant.fallen
    rep = analyze_bag(write_bag(tmp_path / "fall", recs), tmp_path / "out")
    assert rep["fell"] is True and rep["fall"]["reason"] == plant.fall_reason
    assert rep["fall"]["time_s"] == pytest.approx(plant.t, abs=1e-9)
    assert rep["steps"] == plant.step_index
    assert f"**FALL** at t = {plant.t:.3f} s" in (tmp_path / "out" / "report.md").read_text()
    assert len(rep["figures"]) == len(FIGURES)


def test_a_truncated_bag_keeps_what_was_recorded(report, tmp_path):
    """A recorder killed mid-run leaves an MCAP without its summary: read up to the cut."""
    rep_full, _ = report
    folder = Path(rep_full["files"][0]).parent
    data = (folder / "walk_0.mcap").read_bytes()
    (tmp_path / "cut").mkdir()
    (tmp_path / "cut" / "cut_0.mcap").write_bytes(data[: len(data) // 2])
    rep = analyze_bag(tmp_path / "cut", tmp_path / "out")
    assert len(rep["problems"]) == 1 and "read stopped after" in rep["problems"][0]
    assert 0 < rep["steps"] < STEPS and len(rep["figures"]) == len(FIGURES)
    assert rep["costs"]["complete_steps"] == rep["steps"]
    # the terminal summary says so too, next to the numbers, not only report.md
    lines = summary_lines(rep)
    assert f"problem: {rep['problems'][0]}" in lines, lines
    assert any("readable part" in line for line in lines), lines
    md = (tmp_path / "out" / "report.md").read_text()
    assert md.count(rep["problems"][0]) == 2       # at the top and under Notes


def test_biped_analyze_prints_the_truncation_and_exits_0(report, tmp_path):
    """`biped analyze` on a truncated bag: the readable part is analysed (exit code 0) and
    the truncation is in its stdout, not only in report.md."""
    import subprocess

    data = (Path(report[0]["files"][0])).read_bytes()
    (tmp_path / "cut").mkdir()
    (tmp_path / "cut" / "cut_0.mcap").write_bytes(data[: len(data) // 2])
    r = subprocess.run([sys.executable, "-m", "biped_controller.app.cli", "analyze",
                        str(tmp_path / "cut"), "--out", str(tmp_path / "out")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    assert f"problem: {rep['problems'][0]}" in r.stdout.splitlines(), r.stdout
    assert "read stopped after" in r.stdout and "readable part" in r.stdout, r.stdout


def _chunks(path: Path):
    """[(start, end, {topic: messages})] of the chunks of a healthy MCAP file, in file order."""
    from mcap.data_stream import ReadDataStream
    from mcap.reader import SeekingReader
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk

    out = []
    with open(path, "rb") as fh:
        summary = SeekingReader(fh).get_summary()
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            fh.seek(ci.chunk_start_offset + 1 + 8)          # opcode, record length
            counts = {}
            for r in breakup_chunk(Chunk.read(ReadDataStream(fh)), validate_crc=True):
                if isinstance(r, Message):
                    topic = summary.channels[r.channel_id].topic
                    counts[topic] = counts.get(topic, 0) + 1
            out.append((ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length, counts))
    return out


@pytest.mark.parametrize("compression, where", [("zstd", "middle"), ("none", "first")])
def test_a_corrupt_chunk_is_a_problem_and_the_rest_is_read(run, tmp_path, compression, where):
    """One byte flipped mid-file: the chunk it is in fails its CRC check (or cannot be
    decompressed), is skipped and said (report and terminal summary), and the analysis is
    exactly that of the bag without that chunk's messages (not silently different numbers).
    The first chunk also holds the schema and channel records: the summary's copies serve,
    and /robot_description: lost with it, so both analyses name the robot (``robot=``)."""
    _, recs, _ = run
    bag = write_bag(tmp_path / "walk", recs, compression=compression)
    mcap = bag / "walk_0.mcap"
    data = bytearray(mcap.read_bytes())
    chunks = _chunks(mcap)
    k = len(chunks) // 2 if where == "middle" else 0     # that chunk, in its middle
    assert len(chunks) >= 3, len(chunks)
    data[sum(chunks[k][:2]) // 2] ^= 0xFF
    mcap.write_bytes(bytes(data))
    rep = analyze_bag(bag, tmp_path / "out", robot="table1")

    lost = chunks[k][2]
    (problem,) = rep["problems"]
    assert problem.startswith(f"walk_0.mcap: chunk {k + 1} (bytes {chunks[k][0]}-"), problem
    assert f"{sum(lost.values())} messages lost" in problem, (problem, lost)
    assert ("fails its CRC check" in problem or "cannot be decompressed" in problem), problem
    assert f"problem: {problem}" in summary_lines(rep)
    assert (tmp_path / "out" / "report.md").read_text().count(problem) == 2
    # the oracle: the same records without the messages of chunk k, written as a healthy bag
    first = sum(sum(c.values()) for _, _, c in chunks[:k])
    intact = recs[:first] + recs[first + sum(lost.values()):]
    assert {t: sum(1 for r in recs[first:first + sum(lost.values())] if r[0] == t)
            for t in lost} == lost                    # the chunk holds exactly those records
    ref = analyze_bag(write_bag(tmp_path / "intact", intact), tmp_path / "out_intact",
                      robot="table1")
    assert ref["problems"] == []
    paths = ("bag", "files", "out_dir", "figures", "problems")
    assert {key: v for key, v in rep.items() if key not in paths} == \
        {key: v for key, v in ref.items() if key not in paths}
    assert [Path(f).name for f in rep["figures"]] == [Path(f).name for f in ref["figures"]]
    assert 0 < rep["steps"] <= STEPS


# ----------------------------------------------------------------------------- the robot
HAND_WRITTEN = Path(__file__).parent / "data" / "rabbit_hand_written.urdf"
GYRATION_WARNING = "ignore:.*radius of gyration"     # rabbit's inertias warn (docs/robots.md)
RABBIT_STEPS = 3


@pytest.fixture(scope="module")
def rabbit_walk():
    """Three steps of RABBIT on its default gait, recorded twice: as the plant node of
    ``robot:=rabbit`` sends them (biped_urdf on /robot_description, left_*/right_* joints) and
    as that of ``robot:=rabbit_hand_written.urdf`` (the same robot: its URDF verbatim, its own
    joint names, the left leg's joints about -y)."""
    import warnings

    from biped_controller.sim.config import PlantConfig
    from biped_planner.gait import GaitSpec
    from biped_planner.model.dynamics import BipedModel
    from biped_planner.model.params import load_robot, load_urdf_robot
    from biped_planner.planner import Planner

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")                  # rabbit's inertias
        rabbit, urdf = load_robot("rabbit"), load_urdf_robot(HAND_WRITTEN)
    assert urdf.params.robot_id == rabbit.robot_id and -1 in urdf.joints.signs
    plan = Planner(BipedModel(rabbit)).plan(GaitSpec.for_robot(rabbit))
    assert plan.success, plan.message
    yaml_recs, plant = simulate(plan, RABBIT_STEPS, PlantConfig(robot="rabbit"))
    assert plant.step_index == RABBIT_STEPS and not plant.fallen
    urdf_recs, _ = simulate(plan, RABBIT_STEPS, PlantConfig(robot="rabbit"),
                            description=urdf.urdf_text, names=urdf.joints.names,
                            signs=urdf.joints.signs)
    assert [r[2].name for r in urdf_recs if r[0] == "/joint_states"][0] == list(urdf.joints.names)
    return rabbit, urdf, yaml_recs, urdf_recs


def _numbers(rep: dict) -> dict:
    """The report without what names the files, the robot's joints and the notes."""
    return {k: v for k, v in rep.items()
            if k not in ("bag", "files", "out_dir", "figures", "robot", "notes")}


@pytest.mark.filterwarnings(GYRATION_WARNING)
def test_a_rabbit_bag_is_analysed_with_rabbit(rabbit_walk, tmp_path):
    """The model is the bag's /robot_description (rabbit's biped_urdf): 40 kg in the COT, not
    Table 1's 12 kg; without --robot the notes say R/K_T^2 = 1 is the URDF reader's default,
    with ``robot="rabbit"`` they do not, and the numbers are the same (rabbit's are 1)."""
    rabbit, _, recs, _ = rabbit_walk
    bag = write_bag(tmp_path / "rabbit", recs)
    rep = analyze_bag(bag, tmp_path / "out")
    assert rep["robot"]["source"] == "/robot_description" and rep["robot"]["name"] == "rabbit"
    assert rep["robot"]["robot_id"] == rabbit.robot_id
    assert rep["robot"]["total_mass_kg"] == rabbit.total_mass_kg == 40.0
    assert rep["steps"] == RABBIT_STEPS and rep["problems"] == []
    e = rep["energy"]
    assert e["mass_kg"] == 40.0
    assert e["cost_of_transport"] == pytest.approx(
        sum(e["positive_work_per_step_j"]) / (40.0 * 9.81 * e["distance_m"]), rel=1e-12)
    # measured: the walk's COT 0.21 % below the plan's (re-evaluated with rabbit: 0.2372)
    assert e["cost_of_transport"] == pytest.approx(e["plan_cost_of_transport"], rel=0.01)
    (note,) = [n for n in rep["notes"] if "R/K_T^2" in n]
    assert note.startswith("J_L, energy, COT: R/K_T^2 = 1 for every actuated joint")
    md = (tmp_path / "out" / "report.md").read_text()
    assert f"Robot: rabbit ({rabbit.robot_id}, 40 kg) from /robot_description." in md
    assert f"robot: rabbit ({rabbit.robot_id}, 40 kg) from /robot_description" \
        in summary_lines(rep)
    named = analyze_bag(bag, tmp_path / "out_named", robot="rabbit")
    assert not any("R/K_T^2" in n for n in named["notes"])
    assert _numbers(named) == _numbers(rep)


@pytest.mark.filterwarnings(GYRATION_WARNING)
def test_a_urdf_robots_bag_is_read_by_its_joint_names(rabbit_walk, tmp_path):
    """The hand-written URDF's bag: its joint names and -y signs on /joint_states and the
    commands, its text on /robot_description. Read with that URDF's naming, it gives exactly
    the numbers of the rabbit bag; read with the project's names, no joint state matches."""
    from biped_controller.analysis.read import read_bag
    from biped_controller.analysis.run import run_data

    rabbit, urdf, yaml_recs, urdf_recs = rabbit_walk
    ref = analyze_bag(write_bag(tmp_path / "yaml", yaml_recs), tmp_path / "out_yaml")
    bag = write_bag(tmp_path / "urdf", urdf_recs)
    rep = analyze_bag(bag, tmp_path / "out_urdf")
    assert rep["robot"]["joint_names"] == list(urdf.joints.names)
    assert rep["robot"]["joint_signs"] == [-1, -1, -1, 1, 1, 1]
    assert rep["robot"]["robot_id"] == rabbit.robot_id and rep["robot"]["name"] == "rabbit"
    assert rep["problems"] == [] and rep["missing_topics"] == []
    assert _numbers(rep) == _numbers(ref)
    assert rep["energy"]["cost_of_transport"] > 0 and rep["costs"]["J_L_per_step_mean"] > 0
    as_project = run_data(read_bag(bag))              # left_hip, ...: none of them in the bag
    assert as_project.joints is None and as_project.problems[0].startswith("/joint_states: ")


def test_a_bag_without_robot_description_is_refused_naming_it(run, tmp_path):
    """No /robot_description and no robot named: one line naming the topic, before out_dir is
    made (never Table 1 silently); with ``robot=`` the bag is analysed, and a note says so."""
    from biped_planner.checks import FieldError

    _, recs, _ = run
    bag = write_bag(tmp_path / "bare", recs, skip={"/robot_description"})
    with pytest.raises(FieldError, match="^/robot_description: the bag has none") as err:
        analyze_bag(bag, tmp_path / "out")
    assert "--robot" in str(err.value) and "\n" not in str(err.value)
    assert not (tmp_path / "out").exists()
    rep = analyze_bag(bag, tmp_path / "out", robot="table1")
    assert rep["robot"]["source"] == "--robot table1" and rep["robot"]["name"] == "table1"
    assert "robot: the bag has no /robot_description: analysed with --robot table1" \
        in rep["notes"]
    assert rep["steps"] == STEPS and rep["energy"]["mass_kg"] == 12.0


def test_a_robot_that_disagrees_with_the_bag_is_one_warning(report, tmp_path):
    """--robot rabbit on Table 1's bag: one warning line naming both robot_ids; the bag's robot
    is used (12 kg), and the warning opens the report's notes."""
    from biped_planner.model.params import load_robot

    bag = Path(report[0]["files"][0]).parent
    with pytest.warns(UserWarning) as caught:
        rep = analyze_bag(bag, tmp_path / "out", robot="rabbit")
    lines = [str(w.message) for w in caught if str(w.message).startswith("robot:")]
    table1, rabbit = load_robot("table1").robot_id, load_robot("rabbit").robot_id
    assert lines == [f"robot: the bag's /robot_description is robot {table1}, --robot rabbit "
                     f"is robot {rabbit}: analysed with the bag's (its links and limits; "
                     f"R/K_T^2 and gravity from --robot rabbit)"]
    assert rep["notes"][0] == lines[0]
    assert rep["robot"]["robot_id"] == table1 and rep["energy"]["mass_kg"] == 12.0
    assert _numbers(rep) == _numbers(report[0])


def test_biped_analyze_without_robot_description_exits_2_and_takes_robot(run, tmp_path):
    """`biped analyze` on a bag without /robot_description: exit 2, one line naming it, nothing
    written; with --robot table1: analysed (exit 0)."""
    import subprocess

    _, recs, _ = run
    bag = write_bag(tmp_path / "bare", recs, skip={"/robot_description"})
    argv = [sys.executable, "-m", "biped_controller.app.cli", "analyze", str(bag), "--out",
            str(tmp_path / "out")]
    r = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(
        "biped analyze: error: /robot_description: the bag has none"), r.stderr
    assert not (tmp_path / "out").exists()
    r = subprocess.run(argv + ["--robot", "table1"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "robot: table1 (" in r.stdout and "from --robot table1" in r.stdout, r.stdout
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    assert rep["steps"] == STEPS and rep["robot"]["source"] == "--robot table1"


# ----------------------------------------------------------------------------- memory
def _live_messages() -> int:
    """Decoded messages alive now (mcap_ros2's message classes carry ``_full_text``; nested
    messages, e.g. a header and its stamp, count one each)."""
    import gc

    return sum(1 for o in gc.get_objects() if hasattr(type(o), "_full_text"))


def test_the_reader_is_a_generator_that_keeps_no_message(report):
    """BagData.messages() yields one message at a time and keeps none of those it yielded."""
    import inspect

    from biped_controller.analysis.read import read_bag

    bag = read_bag(Path(report[0]["files"][0]).parent)
    stream = bag.messages()
    assert inspect.isgenerator(stream)
    assert bag.decoded == {}                         # nothing read before it is consumed
    worst, n = 0, 0
    for n, (_topic, _t, msg) in enumerate(stream, 1):
        if n % 1000 == 0:
            del msg
            worst = max(worst, _live_messages())
    assert n == sum(bag.decoded.values()) > 10_000 and worst > 0
    # measured: 3 (the message just yielded, a JointCommand, its header and stamp: the
    # generator's own reference until it is resumed; a WalkerState would be 11), whatever the
    # bag's length
    assert worst <= 12, worst
    with pytest.raises(RuntimeError, match="read already"):
        bag.messages()


def test_the_run_data_holds_arrays_not_messages(run, monkeypatch, tmp_path):
    """Building the run data streams the bag: the decoded messages alive while it reads do
    not grow with the bag (a bag twice as long holds as many), and the run data is numpy
    arrays and tuples of shared strings (one object per distinct text)."""
    import mcap_ros2.decoder

    from biped_controller.analysis.read import read_bag
    from biped_controller.analysis.run import run_data

    live = []
    decoder_for = mcap_ros2.decoder.DecoderFactory.decoder_for

    def counting(self, encoding, schema):              # every 1000th message: count them
        dec = decoder_for(self, encoding, schema)

        def decode(data):
            decode.n += 1
            if decode.n % 1000 == 0:
                live.append(_live_messages())
            return dec(data)

        decode.n = 0
        return decode

    monkeypatch.setattr(mcap_ros2.decoder.DecoderFactory, "decoder_for", counting)
    _, recs, _ = run
    worst, rd = {}, None
    for name, records in (("half", recs[: len(recs) // 2]), ("whole", recs)):
        live.clear()
        rd = None                                       # the half's plan message with it
        rd = run_data(read_bag(write_bag(tmp_path / name, records)))
        worst[name] = max(live)
    # measured: 259 and 259: the plan message, kept (a GaitPlan, its 121 trajectory points and
    # their durations: 250 objects), and the messages being decoded; before the streaming
    # reader: 20 237 and 60 237 (every message of the topics read)
    assert worst["whole"] <= 300 and worst["whole"] <= worst["half"] + 10, worst
    for series in (rd.joints, rd.contact, rd.command, rd.walker, rd.chain):
        n = len(series.stamp_ns)
        for name, value in vars(series).items():
            if isinstance(value, tuple):
                assert len(value) == n and len({id(v) for v in value}) <= 3, name
            else:
                assert isinstance(value, np.ndarray) and value.dtype.kind in "ifb", name
                assert len(value) == n, name
    assert len(rd.plan_msgs) == 1                     # the one message kind kept: plans


def test_not_a_bag(tmp_path):
    from biped_controller.analysis import BagError

    with pytest.raises(BagError, match="no .mcap file"):
        analyze_bag(tmp_path, tmp_path / "out")
    with pytest.raises(BagError, match="no such file"):
        analyze_bag(tmp_path / "nope", tmp_path / "out")


# ----------------------------------------------------------------------------- the free functions
def test_sections_are_free_functions_of_the_run_data(run, report, tmp_path):
    """Built from the bag, the run data gives each section alone, in any order, the report's
    numbers; its chain states are those of the messages module's conversion."""
    from biped_controller.analysis import metrics
    from biped_controller.analysis.read import read_bag
    from biped_controller.analysis.run import run_data
    from biped_planner.ros.messages import chain_state_from_joint_state

    plan, recs, _ = run
    model = plan.evaluator().model
    rd = run_data(read_bag(write_bag(tmp_path / "walk", recs)))
    joint_states = [m for topic, _, m, _ in recs if topic == "/joint_states"]
    assert len(rd.chain.q_rad) == len(joint_states)
    for i in (0, len(joint_states) // 2, len(joint_states) - 1):
        q, qd = chain_state_from_joint_state(joint_states[i], rd.chain.stance_leg[i])
        np.testing.assert_array_equal(rd.chain.q_rad[i], q)
        np.testing.assert_array_equal(rd.chain.qd_rad_s[i], qd)
    steps = metrics.steps(rd)
    plans = metrics.plans(rd, model, metrics.plan_reader())
    efforts = metrics.efforts(rd)
    costs = metrics.costs(rd, efforts, steps, plans, model)       # before energy: no order
    energy = metrics.energy(rd, efforts, steps, plans, model)
    rep = report[0]
    assert steps.count == rep["steps"] == STEPS
    assert [e.time_s for e in steps.strikes] == [e["time_s"] for e in rep["step_events"]]
    assert costs.effort.J_L_per_step == rep["costs"]["J_L_per_step"]
    assert costs.impulse.J_H_per_switch == rep["costs"]["J_H_per_switch"]
    assert costs.J_per_step == rep["costs"]["J_per_step"]
    assert energy.cost_of_transport == rep["energy"]["cost_of_transport"]
    assert metrics.tracking(rd).rms_error_rad == rep["tracking"]["rms_error_rad"]


def test_sections_on_a_hand_built_run():
    """RunData is plain data: a contact series alone gives steps and the fall; what it lacks
    is said in notes, not raised."""
    from biped_controller.analysis import metrics
    from biped_controller.analysis.run import ContactSeries, RunData

    stamp_ns = np.arange(6, dtype=np.int64) * 100_000_000                # 0.1 s apart
    contact = ContactSeries(
        stamp_ns=stamp_ns, time_s=stamp_ns * 1e-9, stance_leg=("left",) * 3 + ("right",) * 3,
        step_index=np.array([0, 0, 0, 1, 1, 1]), ground_force_n=np.zeros((6, 2)),
        stance_foot_x_m=np.array([0.0, 0.0, 0.0, 0.2, 0.2, 0.2]),
        fallen=np.array([False] * 5 + [True]), fall_reason=("",) * 5 + ("torso down",))
    rd = RunData(joints=None, contact=contact, command=None, walker=None, plan_msgs=(), chain=None)
    steps = metrics.steps(rd)
    assert steps.source == "/biped/contact" and steps.count == 1 and steps.notes == ()
    (strike,) = steps.strikes
    assert strike.stance_leg == "right" and strike.stamp_ns == 300_000_000
    assert strike.duration_s == pytest.approx(0.3) and strike.stride_m == pytest.approx(0.2)
    fall = metrics.fall(rd)
    assert fall.fell is True and fall.event.reason == "torso down"
    assert fall.event.time_s == pytest.approx(0.5) and fall.controller_modes is None
    efforts = metrics.efforts(rd)
    assert efforts.source is None and efforts.notes[-1].startswith("energy, COT, J_L: skipped")
    plans = metrics.plans(rd, model=None)
    assert plans.plans == () and plans.notes[0].startswith("no /biped/gait_plan")
    assert metrics.energy(rd, efforts, steps, plans, model=None) is None
    costs = metrics.costs(rd, efforts, steps, plans, model=None)
    assert costs.effort is None and costs.impulse is None
    assert costs.notes == ("J_H: skipped (no /biped/command)",)
    assert metrics.tracking(rd) is None and metrics.time_range(rd) == pytest.approx((0.0, 0.5))


def test_torque_demand_on_a_hand_built_run():
    """The torque demand's counting: per run of one step_index, the peak |demand| and the
    periods over the limit from the demand, the controller's count (its largest: it runs
    through the step), the peak sent torque; a step the bag starts in is not whole, a message
    without a demand is not recorded."""
    from types import SimpleNamespace

    from biped_controller.analysis import metrics
    from biped_controller.analysis.run import RunData, WalkerSeries

    nan = math.nan
    demand = np.array([[1.0, -2.0, 0, 0], [41.0, 0, 0, 0],                      # step 2
                       [0, 0, -45.0, 0], [0, 0, 39.0, 0], [0, 0, 50.0, 0],     # step 3
                       [nan] * 4])                                              # step 4
    n = len(demand)
    stamp_ns = np.arange(n, dtype=np.int64) * 1_000_000
    four = np.zeros((n, 4))
    walker = WalkerSeries(
        stamp_ns=stamp_ns, time_s=stamp_ns * 1e-9, reference_rad=four, position_rad=four,
        velocity_rad_s=four, error_rad=four, effort_nm=np.clip(demand, -40, 40),
        phase=np.zeros(n), step_index=np.array([2, 2, 3, 3, 3, 4]), stance_leg=("left",) * n,
        stride_m=np.zeros(n), period_s=np.zeros(n), fallen=np.zeros(n, bool),
        mode=("walking",) * n, reason=("",) * n, demanded_effort_nm=demand,
        saturated_periods=np.array([0, 1, 1, 1, 2, nan]))
    rd = RunData(joints=None, contact=None, command=None, walker=walker, plan_msgs=(),
                 chain=None)
    td = metrics.torque_demand(rd, SimpleNamespace(effort_limit=40.0))
    assert td.recorded and td.effort_limit_nm == 40.0 and td.notes == ()
    s2, s3, s4 = td.steps
    assert (s2.step_index, s2.samples, s2.complete) == (2, 2, False)    # the bag starts in it
    assert (s2.peak_demand_nm, s2.saturated_periods, s2.periods_over_limit) == (41.0, 1, 1)
    assert (s3.step_index, s3.samples, s3.complete) == (3, 3, True)
    assert (s3.peak_demand_nm, s3.saturated_periods, s3.periods_over_limit) == (50.0, 2, 2)
    assert s3.peak_output_nm == 40.0
    assert (s4.step_index, s4.complete, s4.saturated_periods, s4.periods_over_limit) == (
        4, False, None, None)
    assert math.isnan(s4.peak_demand_nm)
    assert td.max_peak_demand_nm == 50.0 and td.total_saturated_periods == 3
    assert metrics.torque_demand(RunData(joints=None, contact=None, command=None, walker=None,
                                         plan_msgs=(), chain=None), None) is None


def test_a_plan_message_that_cannot_be_evaluated_is_a_problem(run):
    from biped_controller.analysis import metrics
    from biped_controller.analysis.run import RunData
    from biped_planner.ros.messages import plan_from_msg, plan_to_msg

    plan = run[0]
    msg = plan_to_msg(plan)
    msg.request_id, msg.swing_params = "no-swing", []
    rd = RunData(joints=None, contact=None, command=None, walker=None, plan_msgs=(msg,), chain=None)
    plans = metrics.plans(rd, plan.evaluator().model, plan_from_msg)
    assert plans.problems == ("plan 'no-swing': not evaluable (no swing_params)",)
    assert plans.plans[0].evaluated is None and plans.used == plans.plans


def test_a_bug_propagates_instead_of_becoming_a_problem(run, tmp_path):
    """A broken model (no effort_limit, read by the torques figure) raises from analyze_bag."""
    model = run[0].evaluator().model

    class NoEffortLimit:
        def __getattr__(self, name):
            if name == "effort_limit":
                raise AttributeError(name)
            return getattr(model, name)

    bag = write_bag(tmp_path / "walk", run[1], skip={"/biped/gait_plan"})
    with pytest.raises(AttributeError, match="effort_limit"):
        analyze_bag(bag, tmp_path / "out", model=NoEffortLimit())


def test_the_analysis_does_not_import_rclpy(report, tmp_path):
    import subprocess

    code = ("import sys\nfrom biped_controller.analysis import analyze_bag\n"
            "rep = analyze_bag(sys.argv[1], sys.argv[2])\n"
            "assert rep['steps'] > 0 and 'rclpy' not in sys.modules, sorted(sys.modules)\n")
    bag = Path(report[0]["files"][0]).parent
    subprocess.run([sys.executable, "-c", code, str(bag), str(tmp_path / "out")], check=True,
                   timeout=300)


def test_bench_memory_measures_biped_analyze_in_a_child(report, tmp_path):
    """`biped bench memory --bag BAG` on an existing bag: the analysis's peak RSS, measured in
    a child process (its figure is benchmark output, not checked here); not a bag: refused
    before anything runs."""
    from biped_controller.analysis import BagError
    from biped_controller.app.bench.memory import bench_memory

    lines = []
    res = bench_memory(Path(report[0]["files"][0]).parent, print_fn=lines.append)
    assert res["analyze_rc"] == 0 and res["analyze_peak_mib"] > 0, (res, lines)
    assert res["recorder_peak_mib"] is None and res["steps"] is None     # not recorded here
    assert len(lines) == 1 and "peak RSS" in lines[0], lines
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="no .mcap file"):
        bench_memory(tmp_path / "empty", print_fn=lines.append)
    assert len(lines) == 1
