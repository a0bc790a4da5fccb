"""Recorder faults and the demo (issue 9, items 7, 8, 11, 14 and the demo's tracebacks).

- the writer on a full disk: the recording stops, the bag is finished in the room reserved
  before (or cut back to its last whole chunk when a write fails anyway), one error, once;
- what a killed recorder loses: the open chunk, at most ``flush_period_s`` old;
- the demo when its recorder child is SIGKILLed or its disk fills up mid-walk: noticed at once,
  one line, the walk's summary, a bag that recover (or nothing) makes whole;
- two graphs in one ROS domain: the demo refuses to start, plant and controller warn;
- an infeasible start-up plan ends the demo at once (exit 1, the planner's message);
- bad demo arguments: one line, exit 2, nothing started.
"""
import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from conftest import ros_env

from biped_controller.app.demo import DemoConfig, run_demo
from biped_controller.bags import writer as bag_writer
from biped_controller.bags.writer import BagWriter

FLUSH_PERIOD_S = 0.5          # the recorder node's default (DEFAULT_FLUSH_PERIOD_S)


def _read_bag(bag: Path):
    """(messages in the summary, messages read with CRCs checked, max log time) of a finished
    one-file bag."""
    from mcap.reader import make_reader

    with open(next(bag.glob("*_0.mcap")), "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        times = [m.log_time for _s, _c, m in reader.iter_messages()]
    return summary.statistics.message_count, len(times), max(times, default=0)


def _rosbags_count(bag: Path) -> int:
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        return sum(1 for _ in reader.messages())


# ----------------------------------------------------------------------------- the writer
def test_a_full_disk_stops_the_bag_and_finishes_it_in_its_reserve(tmp_path, monkeypatch):
    """The reservation before the 4th chunk fails with ENOSPC: one BagWriteError saying so,
    the open chunk dropped, the bag finished with the three chunks before (summary, CRCs,
    metadata.yaml, read by rosbags); later writes are refused quietly."""
    real = os.posix_fallocate
    calls = []

    def full_after_three_chunks(fd, offset, length):
        calls.append(length)
        if len(calls) > 4:                       # 1: the empty bag's end; 2-4: three chunks
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd, offset, length)

    monkeypatch.setattr(os, "posix_fallocate", full_after_three_chunks)
    from biped_controller.bags.writer import BagWriteError

    w = BagWriter(tmp_path / "full", chunk_size=20_000)
    cid = w.add_topic("/chatter", "std_msgs/msg/String")
    errors = []
    for i in range(2000):
        try:
            w.write(cid, 1_000 + i, bytes(100))
        except BagWriteError as exc:
            errors.append(exc)
    assert len(errors) == 1 and errors[0].errno == errno.ENOSPC
    assert "disk full" in str(errors[0]) and "finished with the" in str(errors[0])
    assert w.closed and w.error == str(errors[0]) and w.write(cid, 5_000, b"x") is False
    per_chunk = 20_000 // (100 + bag_writer.MESSAGE_RECORD_OVERHEAD) + 1   # 153 messages
    assert w.close()["message_count"] == 3 * per_chunk
    assert _read_bag(tmp_path / "full")[:2] == (3 * per_chunk, 3 * per_chunk)
    assert (tmp_path / "full" / "metadata.yaml").exists()
    assert _rosbags_count(tmp_path / "full") == 3 * per_chunk


def test_a_failing_write_cuts_the_file_back_to_its_last_whole_chunk(tmp_path, monkeypatch):
    """A write that fails anyway (EIO, or a file system without fallocate): the file ends with
    its last whole chunk, so recover keeps every message written before and reports no
    damaged chunk; the error says so."""
    from biped_controller.bags.recover import recover

    real = bag_writer._DirectFile.write
    chunks = []

    def fails_on_the_3rd_chunk(self, data):
        if len(data) > 1000:                   # a chunk record (the rest: header, indexes)
            chunks.append(len(data))
            if len(chunks) == 3:
                raise OSError(errno.EIO, os.strerror(errno.EIO))
        return real(self, data)

    monkeypatch.setattr(bag_writer._DirectFile, "write", fails_on_the_3rd_chunk)
    from biped_controller.bags.writer import BagWriteError

    w = BagWriter(tmp_path / "eio", chunk_size=20_000)
    cid = w.add_topic("/chatter", "std_msgs/msg/String")
    with pytest.raises(BagWriteError, match="cut back to its last whole chunk") as caught:
        for i in range(2000):
            w.write(cid, 1_000 + i, bytes(100))
    assert caught.value.errno == errno.EIO and "biped bag recover" in str(caught.value)
    monkeypatch.setattr(bag_writer._DirectFile, "write", real)
    kept = w.message_count
    assert kept == 2 * (20_000 // (100 + bag_writer.MESSAGE_RECORD_OVERHEAD) + 1)
    assert not (tmp_path / "eio" / "metadata.yaml").exists()
    result = recover(tmp_path / "eio")
    assert result.saved_messages == kept and not result.dropped
    assert _rosbags_count(tmp_path / "eio") == kept


def test_the_open_chunk_is_at_most_flush_period_old_and_released(tmp_path, monkeypatch):
    """What the writer holds per message (the open chunk) is written once its first message is
    flush_period_s old, on the write path itself (no timer needed), and then released: at
    1 kHz for 5 s of a fake clock with 0.5 s, never more than 501 messages wait, chunks come
    every 0.5 s, and nothing is held after the last flush."""
    clock = {"ns": 0}
    monkeypatch.setattr(bag_writer.time, "monotonic_ns", lambda: clock["ns"])
    w = BagWriter(tmp_path / "aged", flush_period_s=FLUSH_PERIOD_S)
    cid = w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    most = 0
    sizes = []
    real_flush = w._mcap.flush

    def counting_flush():
        sizes.append(w.pending_messages)
        return real_flush()

    monkeypatch.setattr(w._mcap, "flush", counting_flush)
    for i in range(5000):                                    # 1 kHz, 5 s
        clock["ns"] = i * 1_000_000
        w.write(cid, 10**18 + clock["ns"], bytes(284))
        most = max(most, w.pending_messages)
    assert most <= 501
    assert sizes[:9] == [501] * 9                            # a chunk per 0.5 s of messages
    w.flush()
    assert w.pending_messages == 0 and w.message_count == 5000
    w.close()
    assert _read_bag(tmp_path / "aged")[:2] == (5000, 5000)


# ----------------------------------------------------------------------------- the node
def test_the_recorder_node_on_a_full_disk_says_so_in_one_line_and_ends(ros, tmp_path, capfd,
                                                                       monkeypatch):
    """The recorder node's disk fills up while it records: one line on stderr (no
    traceback), finished() and exit code 1, the bag finished with what was written."""
    from rclpy.parameter import Parameter
    from std_msgs.msg import String

    from biped_controller.nodes.recorder_node import RecorderNode
    from biped_planner.ros.qos import RELIABLE

    real = os.posix_fallocate
    calls = []

    def full_after_two_chunks(fd, offset, length):
        calls.append(length)
        if len(calls) > 3:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd, offset, length)

    monkeypatch.setattr(os, "posix_fallocate", full_after_two_chunks)
    recorder = ros.add(RecorderNode(context=ros.context, parameter_overrides=[
        Parameter("output", value=str(tmp_path / "rec")), Parameter("topics", value=["/talk"]),
        Parameter("chunk_size", value=8192), Parameter("discovery_period_s", value=0.05)]))
    talker = ros.add(rclpy.create_node("talker", context=ros.context))
    pub = talker.create_publisher(String, "/talk", RELIABLE)
    assert ros.spin_until(lambda: recorder.publisher_count("/talk") == 1, 30.0)
    sent = 0
    deadline = time.monotonic() + 30.0
    while not recorder.finished() and time.monotonic() < deadline:
        pub.publish(String(data="x" * 200))
        sent += 1
        ros.executor.spin_once(timeout_sec=0.001)
    assert recorder.finished() and recorder.exit_code == 1
    ros.executor.remove_node(recorder)
    recorder.destroy_node()
    err = capfd.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("recorder:")]
    assert len(lines) == 1 and lines[0].startswith("recorder: error: disk full"), err
    assert "Traceback" not in err
    count, read, _t = _read_bag(tmp_path / "rec")
    assert 0 < count == read < sent and (tmp_path / "rec" / "metadata.yaml").exists()


# ----------------------------------------------------------------------------- the demo
class _Killer:
    """A demo progress callback that SIGKILLs the recorder child when step ``at_step`` starts,
    noting the sim time of the kill."""

    def __init__(self, at_step: int):
        self.at = f"step {at_step:3d}"
        self.lines, self.pid, self.sim_s = [], None, None
        self.kill_wall_s = self.noticed_wall_s = None

    def __call__(self, line: str) -> None:
        self.lines.append(line)
        if line.startswith("recording to"):
            self.pid = int(line.rsplit("process ", 1)[1].rstrip(")"))
        if line.startswith(self.at) and self.sim_s is None:
            os.kill(self.pid, signal.SIGKILL)
            self.kill_wall_s = time.monotonic()
            self.sim_s = float(line.split("t =")[1].split()[0])
        if "recorder process died" in line and self.noticed_wall_s is None:
            self.noticed_wall_s = time.monotonic()


def test_sigkill_of_the_recorder_child_mid_walk(tmp_path, domain):
    """kill -9 of the recorder child at step 3: the demo notices within a few control ticks
    (the child's teardown takes the kernel a few ms), says so in one line pointing at biped bag
    recover, stops the walk and returns its summary; recover saves everything the recorder had
    received up to flush_period_s before the kill."""
    from biped_controller.bags.recover import recover
    from biped_controller.control.config import CONTROL_PERIOD_S

    bag = tmp_path / "killed"
    killer = _Killer(at_step=3)
    r = run_demo(DemoConfig(steps=8, eigenvalue=False, bag_dir=str(bag), domain_id=domain,
                            probe_s=0),
                 progress=killer)
    assert killer.sim_s is not None, killer.lines
    assert r["recorder_error"] == "the recorder process died (killed by SIGKILL)"
    assert r["bag_finished"] is False and r["steps_walked"] == 3 and not r["fell"]
    # noticed 3-6 control ticks after the kill on an idle machine (10 runs), 23 once in CI under
    # load: the kernel's teardown of the child takes ~5-15 ms of wall time, whatever a tick
    # costs; so the bound is on the wall time from the kill to the line saying so, and the
    # walk stops at once after it (a few ticks, never a step)
    ticks = round((r["sim_time_s"] - killer.sim_s) / CONTROL_PERIOD_S)
    assert ticks >= 0, ticks
    assert killer.noticed_wall_s - killer.kill_wall_s < 0.25, killer.lines
    assert ticks < 300, ticks                      # less than half a step (600 ticks)
    said = [line for line in killer.lines if "recorder process died" in line]
    assert len(said) == 1 and f"biped bag recover {bag}" in said[0], killer.lines

    result = recover(bag)
    count, read, last_ns = _read_bag(bag)
    assert count == read == result.saved_messages
    # the last message saved was logged (sim time, the recorder's clock) XXX s of sim time
    # before the kill here: the open chunk is at most flush_period_s (wall) old when the
    # recorder takes a message, i.e. flush_period_s x the walk's real-time factor of sim time
    lag_s = killer.sim_s - last_ns / 1e9
    print("last saved message logged", lag_s, "s of sim time before the kill, rtf",
          r["real_time_factor"])
    assert 0 <= lag_s <= (FLUSH_PERIOD_S + 0.15) * max(r["real_time_factor"], 1.0)
    sent = sum(r["messages_per_topic"].values())
    assert 0.5 * sent < read < sent                    # 7877-10656 of ~10 880 here


@pytest.fixture
def small_disk(tmp_path, monkeypatch):
    """A folder on a full-able disk: a 2 MiB tmpfs when one can be mounted here (root), else a
    folder whose recorder child gets ENOSPC from posix_fallocate once its file passes 1.6 MB
    (a sitecustomize on the child's PYTHONPATH). Yields (folder, how). Not less: the writer
    reserves ~1.1 MB before each chunk (a 768 KiB chunk and the bag's end; measured
    2026-12-23), so on 1 MiB the first chunk, when it closed on its size before the first
    flush, found no room and the bag held nothing."""
    import biped_controller.app.demo as demo

    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(disk)],
                             capture_output=True).returncode == 0
    if not mounted:
        inject = tmp_path / "inject"
        inject.mkdir()
        (inject / "sitecustomize.py").write_text(
            "import errno, os\n"
            "_real = os.posix_fallocate\n"
            "def _full(fd, offset, length):\n"
            "    if offset + length > 1_600_000:\n"
            "        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))\n"
            "    return _real(fd, offset, length)\n"
            "os.posix_fallocate = _full\n")
        base = demo._recorder_env
        monkeypatch.setattr(demo, "_recorder_env", lambda cfg: dict(
            base(cfg) or os.environ, PYTHONPATH=os.pathsep.join(
                [str(inject)] + [p for p in [os.environ.get("PYTHONPATH")] if p])))
    try:
        yield disk, "tmpfs" if mounted else "injected"
    finally:
        if mounted:
            if subprocess.run(["umount", str(disk)], capture_output=True).returncode != 0:
                subprocess.run(["umount", "-l", str(disk)], capture_output=True)


def test_a_full_disk_under_the_demo_recorder(small_disk, domain, capfd):
    """The demo's bag on a disk that fills up in the first steps: the recorder child says so in one
    line (no traceback) and finishes the bag with what it had written; the demo says so in one
    line, stops and returns the walk's summary; the bag reads with its CRCs and in rosbags."""
    disk, _how = small_disk
    lines = []
    r = run_demo(DemoConfig(steps=8, eigenvalue=False, bag_dir=str(disk / "bag"),
                            domain_id=domain, probe_s=0), progress=lines.append)
    err = capfd.readouterr().err
    assert "disk full" in r["recorder_error"] and r["bag_finished"] is True, r
    assert r["steps_walked"] < 8 and "analysis" not in r
    said = [line for line in err.splitlines() if line.startswith("recorder:")]
    assert len(said) == 1 and said[0].startswith("recorder: error: disk full"), err
    assert "Traceback" not in err
    assert len([line for line in lines if line.startswith("demo: the recorder stopped")]) == 1
    count, read, _t = _read_bag(disk / "bag")
    assert 0 < count == read and _rosbags_count(disk / "bag") == count
    assert (disk / "bag" / "metadata.yaml").exists()


def test_another_graph_in_the_domain_is_refused_before_anything_starts(ros, tmp_path):
    """A node named plant publishing /joint_states in the domain (another demo): run_demo
    refuses in one line naming it and suggesting a namespace or another domain, before any
    node or bag."""
    from sensor_msgs.msg import JointState

    from biped_controller.app.demo import DomainInUse
    from biped_planner.ros.qos import RELIABLE

    other = ros.add(rclpy.create_node("plant", context=ros.context))
    other.create_publisher(JointState, "/joint_states", RELIABLE)
    bag = tmp_path / "never"
    t0 = time.monotonic()
    with pytest.raises(DomainInUse) as refused:
        run_demo(DemoConfig(steps=2, eigenvalue=False, bag_dir=str(bag), domain_id=ros.domain_id),
                 progress=lambda line: None)
    text = str(refused.value)
    assert text.startswith(f"domain_id: ROS domain {ros.domain_id} is in use: /plant publish")
    assert "/joint_states" in text and "ROS_DOMAIN_ID=" in text and "--domain-id auto" in text
    assert "--namespace /robot2" in text                  # or a namespace of its own
    assert "\n" not in text and not bag.exists()
    assert time.monotonic() - t0 < 15.0                    # no walk, no solve: found in 0.2-3.7 s


def test_biped_demo_in_a_busy_domain_exits_2_in_one_line(ros, tmp_path):
    from rosgraph_msgs.msg import Clock

    other = ros.add(rclpy.create_node("replay", context=ros.context))
    other.create_publisher(Clock, "/clock", 10)
    r = subprocess.run([sys.executable, "-m", "biped_controller.app.cli", "demo", "--steps", "2",
                        "--no-eigenvalue"], capture_output=True, text=True, timeout=120,
                       cwd=tmp_path, env=ros_env(ros.domain_id))
    assert r.returncode == 2, r.stdout + r.stderr
    errors = [line for line in r.stderr.splitlines() if not line.startswith("[")]
    assert len(errors) == 1 and "/replay publish /clock" in errors[0], r.stderr
    assert not (tmp_path / "runs").exists()


def test_plant_and_controller_warn_of_a_second_publisher_of_their_inputs(ros, plan):
    """While walking, a second publisher of /biped/command (plant) and of /biped/plant_state
    (controller): one warning each, naming the publishers."""
    from biped_msgs.msg import GaitPlan, JointCommand, PlantState

    from biped_controller.nodes.controller_node import ControllerNode
    from biped_controller.nodes.plant_node import PlantNode
    from biped_planner.ros.messages import plan_to_msg
    from biped_planner.ros.qos import LATCHED, RELIABLE

    plant = ros.add(PlantNode(context=ros.context))
    controller = ros.add(ControllerNode(context=ros.context))
    planner = ros.add(rclpy.create_node("planner", context=ros.context))
    planner.create_publisher(GaitPlan, "/biped/gait_plan", LATCHED).publish(
        plan_to_msg(plan, planner.get_clock().now().to_msg(), 100.0))
    assert ros.spin_until(lambda: plant.started and controller.controller is not None, 60.0)
    assert ros.spin_until(lambda: plant.plant.step_index >= 0 and controller.tracking.count > 50,
                          60.0)
    assert plant.publisher_watch.warnings == [] and controller.publisher_watch.warnings == []
    intruder = ros.add(rclpy.create_node("intruder", context=ros.context))
    intruder.create_publisher(JointCommand, "/biped/command", RELIABLE)
    intruder.create_publisher(PlantState, "/biped/plant_state", RELIABLE)
    assert ros.spin_until(lambda: plant.publisher_watch.warnings
                          and controller.publisher_watch.warnings, 30.0)
    (p,), (c,) = plant.publisher_watch.warnings, controller.publisher_watch.warnings
    assert p.startswith("2 publishers of /biped/command (/controller, /intruder)"), p
    assert c.startswith("2 publishers of /biped/plant_state (/intruder, /plant)"), c
    assert "ROS_DOMAIN_ID" in p


def test_an_infeasible_start_up_plan_ends_the_demo_at_once(tmp_path, domain):
    """S 0.35 m in 0.2 s is a valid request the planner cannot meet: biped demo ends as soon
    as the planner has answered (not after the 600 s wall-clock timeout) with exit 1 and its
    message, and writes its --json. With --domain-id auto (domain_coordinator): a free domain,
    not the one this test holds."""
    import json

    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "biped_controller.app.cli", "demo", "--stride",
                        "0.35", "--period", "0.2", "--no-bag", "--json", str(tmp_path / "d.json"),
                        "--domain-id", "auto"],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path,
                       env=ros_env(domain))
    assert r.returncode == 1, r.stdout + r.stderr
    assert time.monotonic() - t0 < 60.0            # 9 s here: start-up and the failed solve
    assert "demo: the start-up plan failed: request 'startup': " in r.stdout
    assert "Traceback" not in r.stderr
    result = json.loads((tmp_path / "d.json").read_text())
    assert result["steps_walked"] == 0
    assert result["startup_plan_error"].startswith("request 'startup': ")
    assert result["ros_domain_id"] != domain
    assert f"ROS domain {result['ros_domain_id']} (--domain-id auto)" in r.stdout


@pytest.mark.parametrize("argv, field", [
    (["--steps", "99999999999999999999"], "steps: must be an integer <="),
    (["--bag", "X", "--no-bag"], "--no-bag: not allowed with argument --bag"),
    (["--push-time", "-1"], "push_time_s: must be >= 0"),
    (["--push-time", "nan"], "push_time_s: must be finite"),
    (["--replan-at-step", "-1"], "replan_at_step: must be an integer >= 1"),
    (["--mass-seed", "-1"], "mass_seed: must be an integer >= 0"),
    (["--json", "/proc/version/demo.json"], "json: cannot create /proc/version/demo.json"),
    (["--json", "."], "json: . is a folder"),
    (["--domain-id", "233"], "--domain-id: must be an integer <= 232"),
])
def test_bad_demo_arguments_are_one_line_and_exit_2(argv, field, tmp_path, domain):
    """Refused before anything starts: one line, exit 2, no traceback (from the demo or a
    recorder child), no bag folder."""
    r = subprocess.run([sys.executable, "-m", "biped_controller.app.cli", "demo"] + argv,
                       capture_output=True, text=True, timeout=120, cwd=tmp_path,
                       env=ros_env(domain))
    assert r.returncode == 2, r.stdout + r.stderr
    assert len(r.stderr.splitlines()) == 1 and field in r.stderr, r.stderr
    assert not (tmp_path / "runs").exists() and not (tmp_path / "X").exists()
