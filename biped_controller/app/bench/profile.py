"""``biped bench profile``: where a control tick's microseconds go in the one-process demo.

Two measurements in one run:

1. **The demo, timed by part.** ``biped demo``'s walk (no bag, lockstep, pace fast) with the
   nodes' per-tick callbacks and the cores they call wrapped in wall-clock timers (each call's
   ``time.perf_counter`` difference, summed; the wrappers are removed afterwards). Parts
   nest: a callback's time includes the parts it calls (the plant's command callback holds its
   integration and its publishing). What no wrapped part holds is the executor's own work: the
   DDS takes and deserialisations of every delivery.
2. **The message pattern alone.** The demo's per-tick topics, QoS and subscriptions (the
   plant's /clock, plant state, contact, IMU and joint states; the controller's command and
   walker state; raw joint-state and contact subscriptions of two observers; three nodes on
   sim time) with callbacks that do nothing but answer, in lockstep on one EventsExecutor: the
   floor the messaging sets under any control loop with these topics.
"""
from __future__ import annotations

import collections
import contextlib
import time

#: (module, class, method, label) of the parts timed in the demo.
PARTS = (
    ("biped_controller.nodes.plant_node", "PlantNode", "_on_command",
     "plant: command callback (all below)"),
    ("biped_controller.sim.exact_engine", "ExactPlant", "advance",
     "plant: integration (ExactPlant.advance)"),
    ("biped_controller.nodes.plant_node", "PlantNode", "publish_state",
     "plant: publish the state (5 messages)"),
    ("biped_controller.nodes.controller_node", "ControllerNode", "_on_plant_state",
     "controller: state callback (all below)"),
    ("biped_controller.control.law", "WalkingController", "compute",
     "controller: the law (WalkingController.compute)"),
    ("biped_controller.nodes.controller_node", "ControllerNode", "_publish_state",
     "controller: walker state (fill, publish)"),
    ("biped_planner.nodes.state_publisher_node", "StatePublisherNode", "_on_joint_state",
     "state publisher: joint state callback (raw; TF 1 in 20)"),
    ("biped_planner.nodes.state_publisher_node", "StatePublisherNode", "_on_contact",
     "state publisher: contact callback (raw)"),
    ("rclpy.time_source", "TimeSource", "clock_callback",
     "rclpy: /clock callbacks (3 nodes on sim time)"),
)


@contextlib.contextmanager
def _timed(parts, totals: collections.Counter):
    """Wrap each part's method with a timer adding to ``totals[label]``; unwrap on exit."""
    import importlib

    saved = []
    for module, cls_name, method, label in parts:
        cls = getattr(importlib.import_module(module), cls_name)
        original = getattr(cls, method)

        def timed(*args, _f=original, _label=label, **kwargs):
            t0 = time.perf_counter()
            try:
                return _f(*args, **kwargs)
            finally:
                totals[_label] += time.perf_counter() - t0

        saved.append((cls, method, original))
        setattr(cls, method, timed)
    try:
        yield totals
    finally:
        for cls, method, original in saved:
            setattr(cls, method, original)


def profile_demo(steps: int, domain_id=None) -> dict:
    """The demo's walk with its parts timed: {"wall_us_per_tick", "parts_us_per_tick",
    "real_time_factor", "ticks"}."""
    from biped_controller.app.demo import DemoConfig, run_demo

    with _timed(PARTS, collections.Counter()) as totals:
        r = run_demo(DemoConfig(steps=steps, eigenvalue=False, bag_dir=None, domain_id=domain_id,
                                probe_s=0), progress=lambda line: None)
    ticks = r["messages_per_topic"].get("/biped/plant_state", 0) or 1
    return {"ticks": ticks, "real_time_factor": r["real_time_factor"],
            "wall_us_per_tick": 1e6 * r["wall_time_s"] / ticks,
            "parts_us_per_tick": {label: 1e6 * totals[label] / ticks
                                  for *_, label in PARTS}}


def message_floor(ticks: int = 5000, domain_id=None) -> dict:
    """The demo's per-tick message pattern with empty callbacks (module docstring, 2):
    {"wall_us_per_tick", "cpu_us_per_tick"} (process CPU time, all threads)."""
    import resource

    from biped_msgs.msg import ContactState, JointCommand, PlantState, WalkerState
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, JointState

    from biped_planner.model.joints import PHYSICAL_JOINTS
    from biped_planner.ros.qos import RELIABLE, STREAM
    from biped_planner.ros.runtime import fast_executor, ros_context

    def cpu_s():
        r = resource.getrusage(resource.RUSAGE_SELF)
        return r.ru_utime + r.ru_stime

    with ros_context(domain_id=domain_id) as context:
        import rclpy

        sim = [Parameter("use_sim_time", value=True)]
        plant = rclpy.create_node("floor_plant", context=context)
        controller = rclpy.create_node("floor_controller", context=context,
                                       parameter_overrides=sim)
        observers = [rclpy.create_node(f"floor_observer{i}", context=context,
                                       parameter_overrides=sim) for i in (1, 2)]
        nodes = [plant, controller, *observers]
        executor = fast_executor(context)
        for n in nodes:
            executor.add_node(n)
        pubs = {name: plant.create_publisher(t, topic, STREAM) for name, t, topic in (
            ("clock", Clock, "/clock"), ("state", PlantState, "biped/plant_state"),
            ("contact", ContactState, "biped/contact"), ("imu", Imu, "biped/imu"),
            ("js", JointState, "joint_states"))}
        cmd_pub = controller.create_publisher(JointCommand, "biped/command", STREAM)
        ws_pub = controller.create_publisher(WalkerState, "biped/walker_state", STREAM)
        six = [0.1] * len(PHYSICAL_JOINTS)
        js = JointState(name=list(PHYSICAL_JOINTS), position=six, velocity=six, effort=six)
        contact = ContactState(stance_leg="left", ground_force=[0.0, 300.0])
        msgs = {"clock": Clock(), "state": PlantState(joint_state=js, contact=contact),
                "contact": contact, "imu": Imu(), "js": js}
        cmd = JointCommand(joint_names=["a", "b", "c", "d"], effort=[0.0] * 4,
                           switch_impulse=[0.0] * 4)
        walker = WalkerState(joint_names=["a", "b", "c", "d"])
        done = {"k": 0}

        def publish_state():
            k = done["k"]
            stamp = msgs["clock"].clock
            stamp.sec, stamp.nanosec = k // 1000, (k % 1000) * 1_000_000
            msgs["state"].header.stamp = stamp
            for name in ("clock", "state", "contact", "imu", "js"):
                pubs[name].publish(msgs[name])

        def on_command(_msg):
            done["k"] += 1
            if done["k"] < ticks:
                publish_state()

        def on_state(msg):
            cmd.header.stamp = walker.header.stamp = msg.header.stamp
            cmd_pub.publish(cmd)
            ws_pub.publish(walker)

        plant.create_subscription(JointCommand, "biped/command", on_command, RELIABLE)
        controller.create_subscription(PlantState, "biped/plant_state", on_state, RELIABLE)
        for o in observers:
            o.create_subscription(JointState, "joint_states", lambda d: None, STREAM, raw=True)
            o.create_subscription(ContactState, "biped/contact", lambda d: None, STREAM,
                                  raw=True)
        # until every subscription has matched its publisher
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and not (
                all(p.get_subscription_count() >= 1 for p in pubs.values() if p is not pubs["imu"])
                and cmd_pub.get_subscription_count() >= 1
                and pubs["js"].get_subscription_count() >= 2):
            executor.spin_once(timeout_sec=0.01)
        c0, w0 = cpu_s(), time.perf_counter()
        publish_state()
        while done["k"] < ticks - 1:
            executor.spin_once(timeout_sec=1.0)
        c1, w1 = cpu_s(), time.perf_counter()
        for n in nodes:
            executor.remove_node(n)
            n.destroy_node()
    return {"ticks": ticks, "wall_us_per_tick": 1e6 * (w1 - w0) / ticks,
            "cpu_us_per_tick": 1e6 * (c1 - c0) / ticks}


def bench_profile(steps: int = 10, out=print, domain_id=None) -> dict:
    """Print (and return) both measurements (module docstring)."""
    from biped_controller.app.demo import demo_environment

    demo_environment()
    demo = profile_demo(steps, domain_id=domain_id)
    floor = message_floor(domain_id=domain_id)
    out(f"One-process demo, {steps} steps, lockstep at pace fast: "
        f"{demo['wall_us_per_tick']:.0f} us of wall time per tick "
        f"({demo['real_time_factor']:.2f}x real time); timed parts, us per tick "
        "(a callback includes the parts under it):")
    for label, us in demo["parts_us_per_tick"].items():
        out(f"  {label + ':':<60} {us:6.1f}")
    callbacks = sum(us for label, us in demo["parts_us_per_tick"].items()
                    if "callback" in label)
    out(f"  {'the executor (DDS takes, deserialisation) and the rest:':<60} "
        f"{demo['wall_us_per_tick'] - callbacks:6.1f}")
    out(f"The same topics and subscriptions with empty callbacks ({floor['ticks']} ticks): "
        f"{floor['wall_us_per_tick']:.0f} us wall, {floor['cpu_us_per_tick']:.0f} us CPU per "
        f"tick: at most {1e3 / floor['wall_us_per_tick']:.1f}x real time at 1 kHz from the "
        "messaging alone")
    return {"demo": demo, "floor": floor}
