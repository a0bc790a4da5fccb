"""The walk as separate processes: the node executables ``ros2 run`` and ``walk.launch.py``
start (planner, controller, plant, state publisher; optionally the recorder, recording every
topic on sim time as the launch file does), in lockstep, for a number of steps.

:func:`run_processes` starts them on a ROS domain, starts the walk once the graph is up, waits
for its end by conditions, stops them with SIGINT (as Ctrl-C on a launch) and returns a
summary (keys: :func:`run_processes`). The same nodes as ``biped demo``, each in its own
process, so the two can be compared (``test/test_same_walk.py``: the same footholds and step
times to the bit; ``biped bench loop``: the real-time factor of both).

How a run goes:

1. As ``biped demo``, it first looks ``probe_s`` for another graph publishing the walk's
   topics in the domain and refuses to start if there is one
   (:class:`~biped_controller.app.demo.DomainInUse`): its planner would take our request, its
   controller answer our plant (a node name of ours twice in the graph later:
   ProcessesFailed).
2. The executables are the installed package's: ``<prefix>/lib/biped_locomotion/<name>``,
   the prefix the ament index gives for the package (``AMENT_PREFIX_PATH``, where ``ros2 run``
   looks), else this interpreter's (``sys.prefix``: the venv). Their environment is ours, on
   the given domain; their output goes to ``<name>.log`` in the run's folder.
3. The plant gets ``max_steps`` (it stops stepping there) and a ``summary_json`` file; the
   controller a ``summary_json`` file (written when it is stopped); the planner
   ``plan_at_startup:=false``: this module asks for the start-up gait (a GaitRequest whose
   fields are all at their wire sentinel: the planner's own start-up gait, request id
   ``startup``) once every node is in the graph, the request has matched the planner and, with
   the recorder, the recorder has subscribed to every topic the nodes publish -- so the walk
   starts with everyone listening (``ros2 launch`` cannot wait so: its planner plans at
   start-up).
4. The walk is over when the plant has written its summary (at its last state: ``max_steps``
   steps or a fall) and the controller has answered that state (its
   ``/biped/walker_state`` carries the state's stamp; this module subscribes to it, one more
   reader of that 1 kHz topic, raw: the bytes are decoded only to compare the last stamp).
   With the recorder, it then waits (bounded) until the bag holds what the plant sent and the
   walker states this module received: a recorder behind the walk is not stopped before it
   has taken them. Then every process gets SIGINT (a process still running after
   ``stop_timeout_s`` is killed).

Wall time: from this module's receipt of the controller's answer to the plant's first state
(sim time 0) to its receipt of the answer to the plant's last state, both on
``time.perf_counter``. Between the two the loop makes exactly ``ticks`` control periods, so
``real_time_factor = sim_time_s / wall_time_s`` is the lockstep loop's own pace; the start
(processes, imports, the plan) and the shutdown are not in it. (A first state lost because a
reader had not matched yet is re-sent by the plant's lockstep watchdog after its
``lockstep_timeout_s``; the answer to the re-sent state starts the clock.)
"""
from __future__ import annotations

import collections
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from biped_controller.app.demo import MAX_STEPS, PROBE_S, check_domain_free
from biped_controller.sim.pacing import PACES
from biped_planner import checks

#: The ROS package whose executables are run.
PACKAGE = "biped_locomotion"
#: The walk's node executables, in the order they are started.
NODE_EXECUTABLES = ("planner_node", "controller_node", "plant_node", "state_publisher_node")
#: The recorder's executable (``record=True``).
RECORDER_EXECUTABLE = "recorder_node"


def executable(name: str) -> Path:
    """The installed node executable ``name``: ``<prefix>/lib/biped_locomotion/<name>``, the
    prefix the ament index gives for the package (``AMENT_PREFIX_PATH``, as ``ros2 run``
    finds it), else ``sys.prefix``. FileNotFoundError naming it if it is not there."""
    prefix = Path(sys.prefix)
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    except ImportError:
        pass
    else:
        try:
            prefix = Path(get_package_prefix(PACKAGE))
        except PackageNotFoundError:
            pass
    path = prefix / "lib" / PACKAGE / name
    if not path.exists():
        raise FileNotFoundError(f"{name}: no executable {path} (make setup installs the node "
                                "executables there)")
    return path


class ProcessesFailed(RuntimeError):
    """A run of separate processes did not come up or did not finish (message: what, and the
    end of each process's log)."""


def _log_tails(procs: dict, logs: dict, lines: int = 5) -> str:
    out = []
    for name, proc in procs.items():
        try:
            text = logs[name].read_text(errors="replace").strip().splitlines()[-lines:]
        except OSError:
            text = []
        state = "running" if proc.poll() is None else f"exit code {proc.returncode}"
        out.append(f"{name} ({state}): " + (" | ".join(text) if text else "(no output)"))
    return "; ".join(out)


def _bag_counts(bag: Path) -> dict | None:
    """Messages per topic the bag's MCAP file holds so far (None: no readable file yet)."""
    from biped_controller.bags.check import check
    from biped_controller.bags.files import BagError

    try:
        return check(bag).topics
    except (BagError, OSError, ValueError):      # not created yet, or empty (mmap refuses it)
        return None


def _every(period_s: float, condition):
    """``condition``, evaluated at most every ``period_s`` (spin_until asks after every
    callback, here ~1000 times a second while walking); once true it stays true (the
    conditions here do not go back)."""
    last = {"at": -float("inf"), "true": False}

    def throttled():
        now = time.monotonic()
        if not last["true"] and now - last["at"] >= period_s:
            last["at"] = now
            last["true"] = bool(condition())
        return last["true"]
    return throttled


@dataclass(frozen=True)
class ProcessesConfig:
    """What :func:`run_processes` walks, and how long it waits for each stage (wall clock)."""

    steps: int = 6
    record: bool = False                  # recorder_node too, every topic, on sim time
    pace: str = "fast"                    # the plant's pace (its own default is realtime)
    domain_id: int | None = None          # None: $ROS_DOMAIN_ID
    probe_s: float = PROBE_S              # look this long for another graph in the domain
    start_timeout_s: float = 180.0        # the processes up and listening; the first answer
    walk_timeout_s: float = 600.0         # from the first answer to the plant's last state
    stop_timeout_s: float = 20.0          # SIGINT to exit; then SIGKILL

    def validated(self) -> "ProcessesConfig":
        """Check every field; raise FieldError naming the first bad one. Returns self."""
        checks.integer("steps", self.steps, ge=1, le=MAX_STEPS)
        if self.domain_id is not None:
            checks.integer("domain_id", self.domain_id, ge=0, le=232)
        checks.number("probe_s", self.probe_s, ge=0)
        checks.one_of("pace", self.pace, PACES)
        for name in ("start_timeout_s", "walk_timeout_s", "stop_timeout_s"):
            checks.number(name, getattr(self, name), gt=0)
        return self


def run_processes(steps: int, *, work_dir: str | os.PathLike | None = None, **options) -> dict:
    """Walk ``steps`` steps with the node executables as separate processes (see the module
    docstring); ``options``: the other fields of :class:`ProcessesConfig` (``record``,
    ``domain_id``, ``probe_s``, ``pace``, the timeouts). The run's files (summaries, logs, the
    bag) go to ``work_dir`` (None: a temporary folder, removed at the end).

    Returns ``steps``, ``fell``, ``fall_reason``, ``footholds_m`` (world x of each heel strike's
    new stance foot, m), ``step_times_s`` (sim time of each heel strike, s),
    ``saturated_substeps`` (per heel strike: the plant's substeps at the effort limit in the step
    it ended), ``sim_time_s``, ``ticks`` (control periods walked), ``wall_time_s`` (the module
    docstring), ``real_time_factor``, ``messages_per_topic`` (what the plant sent, per topic:
    its summary), ``walker_states_received`` (by this module), ``controller`` (the
    controller's summary: RMS tracking error, plans used, the peak demand and saturated
    periods per step; None if it wrote none), ``exit_codes`` (per
    executable; 0: stopped by the SIGINT), ``messages_recorded`` (with ``record``: per topic,
    in the finished bag). Before anything starts, :class:`~biped_controller.app.demo.DomainInUse`
    if another graph publishes the walk's topics in the domain (as ``biped demo``: two graphs
    in one domain mix their messages). ProcessesFailed if a stage overran its timeout or a
    process ended on its own."""
    cfg = ProcessesConfig(steps=steps, **options).validated()
    if work_dir is None:
        with tempfile.TemporaryDirectory(prefix="biped-processes-") as tmp:
            return _run(cfg, Path(tmp))
    work = Path(work_dir)
    work.mkdir(parents=True, exist_ok=True)
    return _run(cfg, work)


def _run(cfg: ProcessesConfig, work: Path) -> dict:
    from biped_planner.ros.runtime import ros_context

    plant_json, controller_json = work / "plant.json", work / "controller.json"
    bag = work / "bag"
    for path in (plant_json, controller_json, bag):
        if path.exists():
            raise FileExistsError(f"work_dir: {path} exists (a run's folder is used once)")
    args = {
        "planner_node": ["-p", "plan_at_startup:=false"],
        "controller_node": ["-p", f"summary_json:={controller_json}"],
        "plant_node": ["-p", f"max_steps:={int(cfg.steps)}", "-p",
                       f"summary_json:={plant_json}", "-p", f"pace:={cfg.pace}"],
        "state_publisher_node": [],
    }
    if cfg.record:
        # every topic, log times on the walk's sim time (as walk.launch.py runs it)
        args[RECORDER_EXECUTABLE] = ["-p", f"output:={bag}", "-p", "use_sim_time:=true"]
    commands = {name: [str(executable(name)), "--ros-args", *a] if a else [str(executable(name))]
                for name, a in args.items()}
    env = dict(os.environ)
    if cfg.domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(cfg.domain_id)
    procs, logs = {}, {}
    with ros_context(domain_id=cfg.domain_id) as context:
        check_domain_free(context, cfg.probe_s)      # nothing started yet
        try:
            for name, cmd in commands.items():
                logs[name] = work / f"{name}.log"
                with open(logs[name], "wb") as log:
                    procs[name] = subprocess.Popen(cmd, env=env, stdout=log,
                                                   stderr=subprocess.STDOUT)
            result = _walk(cfg, context, procs, logs, plant_json, bag)
        finally:
            codes = _stop(procs, cfg.stop_timeout_s)
    result["exit_codes"] = codes
    if any(code != 0 for code in codes.values()):
        # what a process that did not stop cleanly was doing (its stacks: _stop asked for them)
        result["logs_of_unclean_stops"] = {
            name: logs[name].read_text(errors="replace")[-6000:]
            for name, code in codes.items() if code != 0}
    result["controller"] = (json.loads(controller_json.read_text())
                            if controller_json.exists() else None)
    if cfg.record:
        result["messages_recorded"] = _bag_counts(bag) or {}
    return result


def _stop(procs: dict, timeout_s: float) -> dict:
    """SIGINT to every process still running, then wait; kill what outlives ``timeout_s``.
    Returns the exit codes."""
    for proc in procs.values():
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    deadline = time.monotonic() + timeout_s
    for proc in procs.values():
        try:
            proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGUSR1)    # its threads' stacks into its log (run_node)
            time.sleep(1.0)
            proc.kill()
            proc.wait()
    return {name: proc.returncode for name, proc in procs.items()}


def _walk(cfg: ProcessesConfig, context, procs, logs, plant_json: Path, bag: Path) -> dict:
    """Wait for the graph, ask for the plan, wait for the end; the summary without the
    controller's and the bag's parts."""
    import rclpy
    from biped_msgs.msg import GaitRequest, WalkerState
    from rclpy.node import NodeNameNonExistentError
    from rclpy.serialization import deserialize_message

    from biped_controller.control.config import CONTROL_PERIOD_S
    from biped_controller.nodes import controller_node, plant_node, recorder_node
    from biped_planner.nodes import planner_node, state_publisher_node
    from biped_planner.ros.qos import REQUEST_QOS, STREAM
    from biped_planner.ros.runtime import fast_executor, spin_until

    names = {planner_node.NODE_NAME, controller_node.NODE_NAME, plant_node.NODE_NAME,
             state_publisher_node.NODE_NAME}
    node = rclpy.create_node("walk_processes", context=context)
    executor = fast_executor(context)
    executor.add_node(node)
    answers = {"n": 0, "first_s": None, "last_s": None, "last": None}

    def on_answer(data):        # raw: one argument (the EventsExecutor passes no MessageInfo)
        now = time.perf_counter()
        answers["n"] += 1
        if answers["first_s"] is None:
            answers["first_s"] = now
        answers["last_s"], answers["last"] = now, data

    sub = node.create_subscription(WalkerState, "/biped/walker_state", on_answer, STREAM,
                                   raw=True)
    request = node.create_publisher(GaitRequest, "/biped/gait_request", REQUEST_QOS)

    def died():
        return [n for n, p in procs.items() if p.poll() is not None]

    def recorder_listens():
        published = set()
        for name in names:
            try:
                topics = node.get_publisher_names_and_types_by_node(name, "/")
            except NodeNameNonExistentError:       # gone from the graph
                return False
            published |= {t for t, _ in topics if t not in ("/rosout", "/parameter_events")}
        return bool(published) and all(
            any(i.node_name == recorder_node.NODE_NAME
                for i in node.get_subscriptions_info_by_topic(topic))
            for topic in published)

    def ready():
        present = collections.Counter(n for n, _ in node.get_node_names_and_namespaces())
        wanted = names | ({recorder_node.NODE_NAME} if cfg.record else set())
        if any(present[n] > 1 for n in wanted):          # another graph came into the domain
            raise ProcessesFailed("two nodes of one name in ROS domain "
                                  f"{context.get_domain_id()}: "
                                  f"{', '.join(sorted(n for n in wanted if present[n] > 1))}")
        return (all(present[n] == 1 for n in wanted) and request.get_subscription_count() >= 1
                and sub.get_publisher_count() >= 1
                and (not cfg.record or recorder_listens()))

    def stage(condition, timeout_s: float, period_s: float, failure: str) -> None:
        """Spin until ``condition`` (checked every ``period_s``); ProcessesFailed saying
        ``failure`` on a timeout or if a process ended."""
        done = _every(period_s, condition)
        if not spin_until(executor, lambda: died() or done(), timeout_s=timeout_s) \
                or died() or not done():
            ended = died()
            why = (f"{', '.join(ended)} ended" if ended else f"not within {timeout_s:g} s")
            raise ProcessesFailed(f"{failure} ({why}): {_log_tails(procs, logs)}")

    try:
        stage(ready, cfg.start_timeout_s, 0.05, "the nodes did not come up")
        request.publish(GaitRequest(request_id="startup"))    # the planner's start-up gait
        # the walk has started once the controller answers the plant's first state
        stage(lambda: answers["n"] > 0, cfg.start_timeout_s, 0.05,
              "the walk did not start (no answer to the plant's first state)")
        stage(plant_json.exists, cfg.walk_timeout_s, 0.02,
              "the plant did not reach its last state")
        plant = json.loads(plant_json.read_text())
        last = plant_node.stamp_of(plant["sim_time_s"])
        decoded = {"data": None, "stamp": None}

        def answered():             # the latest walker state answers the plant's last state
            if answers["last"] is not decoded["data"]:
                decoded["data"] = answers["last"]
                decoded["stamp"] = deserialize_message(answers["last"], WalkerState).header.stamp
            return decoded["stamp"] == last

        stage(answered, 30.0, 0.0, "the controller did not answer the plant's last state")
        wall_s = answers["last_s"] - answers["first_s"]
        if cfg.record:
            expected = dict(plant["messages_per_topic"], **{"/biped/walker_state": answers["n"]})

            def recorded():
                counts = _bag_counts(bag) or {}
                return all(counts.get(t, 0) >= n for t, n in expected.items())

            # a scan reads the whole bag so far: at most every 0.5 s
            spin_until(executor, _every(0.5, recorded), timeout_s=30.0)
    finally:
        executor.remove_node(node)
        node.destroy_node()
    ticks = int(round(plant["sim_time_s"] / CONTROL_PERIOD_S))
    return {"steps": plant["steps"], "fell": plant["fell"], "fall_reason": plant["fall_reason"],
            "footholds_m": plant["footholds_m"], "step_times_s": plant["step_times_s"],
            "saturated_substeps": plant["saturated_substeps"],
            "sim_time_s": plant["sim_time_s"], "ticks": ticks, "wall_time_s": wall_s,
            "real_time_factor": plant["sim_time_s"] / wall_s if wall_s > 0 else float("nan"),
            "messages_per_topic": plant["messages_per_topic"],
            "walker_states_received": answers["n"]}
