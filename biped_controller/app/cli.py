"""The ``biped`` command line: one entry point for every tool of the package.

Bad input exits with code 2 and a one-line message naming the field, never a traceback.
Heavy modules (CasADi models, rclpy) are imported by the sub-command that needs them.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from biped_controller.app.demo import DemoConfig
from biped_controller.control.config import MODES
from biped_controller.sim.config import ENGINES
from biped_controller.sim.pacing import PACES
from biped_planner.checks import OneLineParser, arg_type, integer, number
from biped_planner.gait import IMPULSE_MODELS, METHODS, TORSO_MODES, GaitSpec, PlannerOptions

EXIT_BAD_INPUT = 2


class UsageError(Exception):
    """Bad user input; printed as one line, exit code 2."""


class _Parser(OneLineParser):
    """The ``biped`` parsers: argparse's own errors are one line, exit 2, named ``biped``."""

    def error(self, message):
        """Print ``message`` as one line and exit 2."""
        sys.stderr.write(f"biped: error: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


# ----------------------------------------------------------------------------- model
def _cmd_model(args) -> int:
    from biped_planner.model.dynamics import BipedModel
    from biped_planner.model.urdf import RobotDescription, chain_urdf, shipped_urdf_path

    if args.mjcf:                                      # the output file: checked before the work
        from biped_planner.fileio import check_output_file

        check_output_file("mjcf", args.mjcf)
    description = RobotDescription.of(args.robot)      # a URDF robot's biped URDF: its own
    params = description.params
    if args.mjcf:
        from biped_controller.sim.config import PlantConfig
        from biped_controller.sim.mjcf import mjcf_xml
        from biped_planner.fileio import write_text_atomic

        # the MuJoCo plant's own MJCF, its default contact settings (PlantConfig's mujoco_*)
        write_text_atomic(args.mjcf, mjcf_xml(params, PlantConfig()))
        sys.stdout.write(f"wrote {args.mjcf}\n")
        return 0
    if args.urdf:
        sys.stdout.write(chain_urdf(params) if args.urdf == "chain" else description.urdf_text)
        return 0
    model = BipedModel(params)
    summary = {
        "total_mass_kg": model.total_mass,
        "leg_length_m": params.leg_length_m,
        "links": [{"length_m": float(L), "mass_kg": float(mk), "inertia_kgm2": float(i)}
                  for L, mk, i in zip(model.lengths, model.masses, model.inertias, strict=True)],
        "gravity_mps2": model.gravity,
        "effort_limit_nm": model.effort_limit,
        "velocity_limit_radps": model.velocity_limit,
        "rotor_inertia_kgm2": dict(zip(("hip", "knee"), params.rotor_inertia_kgm2, strict=True)),
        "knee_limits_rad": list(params.knee_limits_rad),
        "robot_id": params.robot_id,
        "chain_urdf": str(shipped_urdf_path("five_link_chain.urdf")),
        "biped_urdf": str(shipped_urdf_path("biped.urdf")),
    }
    json.dump(summary, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


# ----------------------------------------------------------------------------- plan
def _cot_text(plan) -> str:
    """", cost of transport X, zero-dynamics eigenvalue Y" of a converged plan (nothing for a
    failed one)."""
    if not plan.success:
        return ""
    return (f", cost of transport {plan.cost_of_transport():.4g}, zero-dynamics eigenvalue "
            f"(sigma+/sigma-)^2 {plan.zero_dynamics_eigenvalue():.3f}")


def _spec_from_args(args, robot):
    """The request: ``robot``'s default gait, then what the command line gives."""
    from biped_planner.gait import GaitSpec

    given = {"stride_m": args.stride, "period_s": args.period,
             "impulse_weight": args.impulse_weight, "swing_height_m": args.swing_height,
             "touchdown_speed_mps": args.touchdown_speed, "pulse_duration_s": args.pulse_duration}
    return GaitSpec.for_robot(robot).replace(
        **{k: v for k, v in given.items() if v is not None}, use_impulse=not args.no_impulse,
        modes=args.modes, method=args.method, torso=args.torso,
        impulse_model=args.impulse_model,
        max_zero_dynamics_eigenvalue=args.max_zero_dynamics_eigenvalue)


def _planner_from_args(args):
    from biped_planner.gait import PlannerOptions
    from biped_planner.planner import Planner

    options = PlannerOptions(nodes=args.nodes, verbose=args.verbose,
                             multi_start=args.multi_start).validated()
    model = _robot_model(args)
    return Planner(model, options, progress=lambda msg: sys.stderr.write(f"biped plan: {msg}\n"))


def _cmd_plan(args) -> int:
    from biped_planner.fileio import check_output_file

    for field_name in ("json", "plot"):              # output files: checked before the work
        if getattr(args, field_name):
            check_output_file(field_name, getattr(args, field_name))
    planner = _planner_from_args(args)
    spec = _spec_from_args(args, planner.model.params)
    spec = spec.validated(planner.model.params)   # bad input: exit 2 before any build
    plan = planner.plan(spec)
    sys.stdout.write(
        f"{'OK' if plan.success else 'FAILED'}: {plan.message}\n"
        f"  J = {plan.cost:.6g} (J_L = {plan.cost_continuous:.6g}, J_H = {plan.cost_impulse:.6g}), "
        f"solve {plan.solve_time_s * 1e3:.1f} ms + build {plan.build_time_s:.2f} s, "
        f"{plan.iterations} iterations, violation {plan.constraint_violation:.2g}\n"
        f"  impulses {[round(float(x), 4) for x in plan.impulse_torques]} N m s, "
        f"ground impulse {[round(float(x), 4) for x in plan.ground_impulse]} N s, "
        f"min normal force {plan.min_normal_force_n:.1f} N, CoM height range "
        f"{plan.com_height_range_m * 100:.2f} cm, "
        f"max |ankle torque| {plan.max_abs_ankle_torque:.2g} N m"
        f"{_cot_text(plan)}\n")
    note = plan.stability_note()
    if note:
        sys.stdout.write(f"  note: {note}\n")
    if plan.success and spec.impulse_model == "pulse":
        limit = planner.model.effort_limit
        sys.stdout.write(
            f"  pulse over {spec.pulse_duration_s * 1e3:g} ms: torques "
            f"{[round(float(x), 3) for x in plan.pulse_torque_nm()]} N m, peak demand "
            f"{plan.peak_demand_nm():.2f} N m of {limit:g} (1 kHz), the joints left behind "
            f"the ideal jump by at most {plan.pulse_lag_bound_rad() * 1e3:.2f} mrad\n")
    if args.json:
        from biped_planner.fileio import write_text_atomic

        write_text_atomic(args.json, plan.to_json())
        sys.stdout.write(f"  wrote {args.json}\n")
    if args.plot:
        from biped_planner.plots import plot_plan

        sys.stdout.write(f"  wrote {plot_plan(plan, args.plot)}\n")
    return 0 if plan.success else 1


def _robot_model(args):
    """The model of ``--robot`` (ParamsError naming ``robot`` for a bad one)."""
    from biped_planner.model.dynamics import BipedModel
    from biped_planner.model.params import load_robot

    return BipedModel(load_robot(args.robot))


def _add_robot_argument(p):
    from biped_planner.model.params import DEFAULT_ROBOT, shipped_robots

    p.add_argument("--robot", default=DEFAULT_ROBOT, metavar="NAME|FILE",
                   help=f"a shipped robot ({', '.join(shipped_robots())}), a robot YAML or a "
                        f"URDF (default: {DEFAULT_ROBOT}, the paper's Table 1)")


def _add_impulse_arguments(p):
    """--impulse-model, --pulse-duration (GaitSpec's; the duration's default: the robot's) and
    --max-zero-dynamics-eigenvalue."""
    d = GaitSpec()
    p.add_argument("--impulse-model", default=d.impulse_model, choices=IMPULSE_MODELS,
                   help="the switch impulses: ideal (zero time, the paper's) or pulse (torque "
                        "pulses du/D at the step's start, within the effort limit)")
    p.add_argument("--pulse-duration", type=float, metavar="S",
                   help=f"pulse: the impulses' duration D (s; default: the robot's; Table 1: "
                        f"{d.pulse_duration_s})")
    p.add_argument("--max-zero-dynamics-eigenvalue", type=float, metavar="L",
                   default=d.max_zero_dynamics_eigenvalue,
                   help="bound on (sigma+/sigma-)^2, the step-map eigenvalue of the zero "
                        "dynamics: a stability margin (docs/planner.md; default 0: no bound)")


def _add_gait_arguments(p):
    """The request's fields (defaults: the robot's default gait, GaitSpec.for_robot: its
    file's, else Table 1's carried to its units) and the planner's options."""
    d = GaitSpec()
    p.add_argument("--stride", type=float, metavar="M",
                   help=f"step length, foothold to foothold (m; default: the robot's default "
                        f"gait; Table 1: {d.stride_m})")
    p.add_argument("--period", type=float, metavar="S",
                   help=f"step period t_f (s; default: the robot's; Table 1: {d.period_s})")
    p.add_argument("--impulse-weight", type=float, metavar="W",
                   help=f"the paper's W (1/s; default: the robot's; Table 1: {d.impulse_weight})")
    p.add_argument("--modes", type=int, default=d.modes, metavar="N", help="Fourier modes N")
    p.add_argument("--no-impulse", action="store_true",
                   help="drop the odd sine terms (paper's Fig. 4)")
    p.add_argument("--swing-height", type=float, metavar="M",
                   help=f"swing-foot apex (m; default: the robot's; Table 1: {d.swing_height_m})")
    p.add_argument("--touchdown-speed", type=float, metavar="M/S",
                   help=f"downward swing-foot speed at heel strike (m/s; default: the "
                        f"robot's; Table 1: {d.touchdown_speed_mps})")
    p.add_argument("--torso", default=d.torso, choices=TORSO_MODES,
                   help="exact or linear (the paper's Eq. 27)")
    _add_impulse_arguments(p)
    p.add_argument("--method", default=d.method, choices=METHODS, help="the transcription")
    p.add_argument("--nodes", type=int, default=PlannerOptions.nodes, metavar="K",
                   help="Chebyshev-Lobatto intervals")
    p.add_argument("--multi-start", type=int, default=PlannerOptions.multi_start, metavar="N",
                   help="extra starts after a failure")
    _add_robot_argument(p)
    p.add_argument("--verbose", action="store_true", help="print the solver's iterations")


def _cmd_figures(args) -> int:
    from biped_planner.figures import DEFAULT_WEIGHTS, make_figures
    from biped_planner.planner import Planner

    weights = args.weights or DEFAULT_WEIGHTS
    planner = Planner(_robot_model(args))
    result = make_figures(args.out, planner=planner, weights=weights,
                          progress=lambda msg: sys.stdout.write(f"  {msg}\n"))
    for path in result["files"].values():
        sys.stdout.write(f"wrote {path}\n")
    sys.stdout.write(Path(result["files"]["summary_md"]).read_text())
    return 0


def _weights(text: str) -> tuple:
    """``--weights W1,W2,...``: finite W >= 0 (argparse type)."""
    convert = arg_type(number, ge=0)
    return tuple(convert(w) for w in text.split(","))


def _cmd_bench(args) -> int:
    def say(line):  # the benches' printer
        return sys.stdout.write(line + "\n")

    if args.what == "planner":
        from biped_controller.app.bench.planner import bench_planner
        bench_planner(repeats=args.repeats, out=say, model=_robot_model(args))
        return 0
    if args.what == "recorder":
        from biped_controller.app.bench.recorder import bench_recorder

        res = bench_recorder(rates=args.rates, duration_s=args.duration, print_fn=say)
        return 0 if res["sustained"] else 1
    if args.what == "replay":
        from biped_controller.app.bench.replay import bench_replay

        if not args.bag:
            raise UsageError("bag: give the bag to replay: biped bench replay --bag BAG")
        res = bench_replay(args.bag, rate=args.rate, repeats=args.repeats, print_fn=say)
        return 0 if not any(r["lost"] for r in res["runs"]) else 1
    if args.what == "memory" and args.walk_steps is not None:
        from biped_controller.app.bench.memory import bench_walk_memory

        res = bench_walk_memory(args.walk_steps, print_fn=say)
        return 0 if res["rc"] == 0 and res["rss_end_mib"] is not None else 1
    if args.what == "memory":
        from biped_controller.app.bench.memory import DEFAULT_STEPS, bench_memory

        res = bench_memory(args.bag, steps=args.steps if args.steps is not None
                           else DEFAULT_STEPS, print_fn=say)
        return 0 if res["analyze_rc"] == 0 else 1
    if args.what == "engines":
        from biped_controller.app.bench.engines import bench_engines

        bench_engines(steps=args.steps if args.steps is not None else 20, out=say,
                      plot=args.plot)
        return 0
    if args.what == "impulses":
        from biped_controller.app.bench.impulses import DEFAULT_STEPS, bench_impulses

        bench_impulses(steps=args.steps if args.steps is not None else DEFAULT_STEPS, out=say,
                       plot=args.plot, progress=lambda line: sys.stderr.write(
                           f"biped bench impulses: {line}\n"))
        return 0
    if args.what == "profile":
        from biped_controller.app.bench.profile import bench_profile

        bench_profile(steps=args.steps if args.steps is not None else 10, out=say)
        return 0
    from biped_controller.app.bench.loop import bench_loop

    bench_loop(steps=args.steps if args.steps is not None else 10, out=say)
    return 0


def _cmd_demo(args) -> int:
    from biped_controller.app.demo import (
        demo_environment,
        mass_factors_for,
        run_demo,
        summary_lines,
        write_json,
    )
    from biped_controller.app.recorder_process import RecorderDied
    from biped_planner.fileio import check_output_file
    from biped_planner.model.params import load_robot

    factors = mass_factors_for(args.mass_scale, args.mass_seed)
    robot = load_robot(args.robot)
    gait = GaitSpec.for_robot(robot)                 # the robot's default gait, unless given
    cfg = DemoConfig(steps=args.steps,
                     stride_m=gait.stride_m if args.stride is None else args.stride,
                     period_s=gait.period_s if args.period is None else args.period,
                     mass_factors=factors, push_ns=args.push, push_time_s=args.push_time,
                     mode=args.mode, replan_stride_m=args.replan_stride,
                     replan_at_step=args.replan_at_step, eigenvalue=not args.no_eigenvalue,
                     bag_dir=None if args.no_bag else (args.bag or ""),
                     domain_id=args.domain_id, robot=args.robot, namespace=args.namespace,
                     pace=args.pace, engine=args.engine, impulse_model=args.impulse_model,
                     pulse_duration_s=(gait.pulse_duration_s if args.pulse_duration is None
                                       else args.pulse_duration),
                     max_zero_dynamics_eigenvalue=args.max_zero_dynamics_eigenvalue)
    cfg.validated(robot)                             # bad input: exit 2 before anything starts
    if args.json:                                    # the results must not be lost at the end
        check_output_file("json", args.json)
    demo_environment()
    sys.stdout.write(f"biped demo: {cfg.robot}, {cfg.steps} steps, S = {cfg.stride_m} m, "
                     f"t_f = {cfg.period_s} s, link mass factors {[round(f, 3) for f in factors]}"
                     + (f", push {cfg.push_ns} N s" if cfg.push_ns else "")
                     + (f", engine {cfg.engine}" if cfg.engine != "exact" else "") + "\n")
    try:
        result = run_demo(cfg, progress=lambda line: sys.stdout.write(line + "\n"))
    except RecorderDied as exc:                      # while starting: nothing was walked
        sys.stderr.write(f"biped demo: error: {exc}\n")
        return 1
    for line in summary_lines(result):
        sys.stdout.write(line + "\n")
    if result.get("bag"):
        sys.stdout.write(f"bag: {result['bag']}\n")
    if args.json:
        write_json(result, args.json)
        sys.stdout.write(f"wrote {args.json}\n")
    if result.get("interrupted"):
        # Ctrl-C: what was walked is reported, the bag finished
        return 130
    # a failed start-up plan, a dead recorder, a fall or a short walk: 1
    ok = (not result["fell"] and result["steps_walked"] >= args.steps
          and "recorder_error" not in result)
    return 0 if ok else 1



def _cmd_analyze(args) -> int:
    from biped_controller.analysis import analyze_bag, summary_lines

    # BagError, no /robot_description without --robot, a bad --robot (ValueErrors): exit 2
    report = analyze_bag(args.bag, args.out, robot=args.robot, namespace=args.namespace)
    for line in summary_lines(report):
        sys.stdout.write(line + "\n")
    sys.stdout.write(f"wrote {args.out}/report.md, report.json and {len(report['figures'])} "
                     f"figures\n")
    return 0


def _cmd_bag(args) -> int:
    if args.what == "check":
        from biped_controller.bags.check import main as check_main

        return check_main(list(args.args))
    from biped_controller.bags.recover import main as recover_main

    return recover_main(list(args.args))


def _cmd_replay(args) -> int:
    from biped_controller.app.replay import main as replay_main

    return replay_main(list(args.args))


# ----------------------------------------------------------------------------- nodes
#: ``biped node NAME`` -> module with a ``main(args)`` taking ROS arguments.
NODES = {
    "description": "biped_planner.nodes.description_node",
    "planner": "biped_planner.nodes.planner_node",
    "controller": "biped_controller.nodes.controller_node",
    "plant": "biped_controller.nodes.plant_node",
    "recorder": "biped_controller.nodes.recorder_node",
    "replay": "biped_controller.nodes.replay_node",
    "state_publisher": "biped_planner.nodes.state_publisher_node",
}


def _cmd_node(args) -> int:
    import importlib

    module = importlib.import_module(NODES[args.name])
    return module.main([sys.argv[0]] + list(args.ros_args))


def _cmd_params(args) -> int:
    from biped_controller.app.parameter_docs import parameters_markdown
    from biped_planner.fileio import write_text_atomic

    text = parameters_markdown(NODES)
    if args.output:
        write_text_atomic(args.output, text)
    else:
        sys.stdout.write(text)
    return 0


# ----------------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="biped", description="Optimal walking of a planar five-link biped "
                     "(Tsujita, Tsuchiya & Kawano 1999) on ROS 2.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("model", help="print the robot model (Table 1) or its URDF, or write its "
                       "MuJoCo MJCF")
    _add_robot_argument(p)
    out = p.add_mutually_exclusive_group()
    out.add_argument("--urdf", choices=["chain", "biped"],
                     help="print a URDF instead of the summary")
    out.add_argument("--mjcf", metavar="FILE",
                     help="write the MJCF the MuJoCo plant (--engine mujoco) builds for the "
                          "robot, with the default contact settings (mujoco.viewer, simulate)")
    p.set_defaults(func=_cmd_model)

    p = sub.add_parser("plan", help="plan one optimal step (the paper's method)")
    _add_gait_arguments(p)
    p.add_argument("--json", metavar="FILE", help="write the plan as JSON")
    p.add_argument("--plot", metavar="FILE.png",
                   help="write a PNG: stick figure, joint angles, torques")
    p.set_defaults(func=_cmd_plan)

    p = sub.add_parser("figures", help="reproduce the paper's Figs. 4-6 and the W table")
    p.add_argument("--out", required=True, metavar="DIR")
    _add_robot_argument(p)
    p.add_argument("--weights", type=_weights, metavar="W1,W2,...",
                   help="impulse weights for Fig. 6 (default 7 values)")
    p.set_defaults(func=_cmd_figures)

    p = sub.add_parser("bench", help="benchmarks that print measured figures")
    p.add_argument("what", choices=["planner", "loop", "profile", "recorder", "replay",
                                    "memory", "engines", "impulses"])
    _add_robot_argument(p)                          # planner: the robot planned for
    p.add_argument("--bag", metavar="BAG",
                   help="replay: the bag (folder or .mcap) to replay; memory: the bag to analyse "
                        "(recorded there first if it does not exist; none: a temporary 200-step "
                        "bag, removed afterwards)")
    p.add_argument("--rate", type=arg_type(number, gt=0), default=1.0,
                   help="replay: playback speed factor")
    p.add_argument("--rates", type=arg_type(number, gt=0), nargs="+",
                   default=[1000.0, 2000.0, 4000.0], help="recorder: message rates (1/s)")
    p.add_argument("--duration", type=arg_type(number, gt=0), default=3.0,
                   help="recorder: seconds per rate")
    p.add_argument("--repeats", type=arg_type(integer, int, ge=1), default=5,
                   help="planner, replay: runs per figure")
    p.add_argument("--steps", type=arg_type(integer, int, ge=1), default=None,
                   help="loop, profile: steps to walk (default 10); engines: steps each "
                        "engine walks (default 20, at least 4); impulses: steps each gait "
                        "walks in each engine (default 100); memory: steps of the recorded "
                        "walk (default 200)")
    p.add_argument("--plot", metavar="FILE.png",
                   help="engines: draw the step periods and the momentum mismatch per strike "
                        "there; impulses: the peak demanded torque per step")
    p.add_argument("--walk-steps", type=arg_type(integer, int, ge=1), default=None, metavar="N",
                   help="memory: instead, the resident set of 'biped demo --steps N --no-bag' "
                        "after warm-up, at the end and its growth per 1000 steps")
    p.set_defaults(func=_cmd_bench)

    p = sub.add_parser("demo", help="walk the robot: planner, controller and plant nodes "
                       "in one process")
    d = DemoConfig
    _add_robot_argument(p)
    p.add_argument("--steps", type=int, default=d.steps)
    p.add_argument("--stride", type=float, metavar="M",
                   help=f"default: the robot's default gait; Table 1: {d.stride_m}")
    p.add_argument("--period", type=float, metavar="S",
                   help=f"default: the robot's default gait; Table 1: {d.period_s}")
    _add_impulse_arguments(p)
    p.add_argument("--json", metavar="FILE")
    p.add_argument("--mass-scale", type=float, metavar="X",
                   help="scale every link's mass and inertia")
    p.add_argument("--mass-seed", type=int, metavar="K",
                   help="seeded factor in [0.9, 1.1] per link")
    p.add_argument("--push", type=float, default=d.push_ns, metavar="N*S",
                   help="horizontal impulse on the torso")
    p.add_argument("--push-time", type=float, metavar="S",
                   help="default: the middle of the 5th step")
    p.add_argument("--mode", default=d.mode, choices=MODES)
    p.add_argument("--pace", default=d.pace, choices=PACES,
                   help="fast: as fast as the loop goes (default); realtime: sim time held back "
                        "to wall time (what ros2 run and the launch file do)")
    p.add_argument("--engine", default=d.engine, choices=ENGINES,
                   help="the plant's engine: exact (the project's hybrid model, default) or "
                        "mujoco (MuJoCo, stiff point-foot contacts; no step-map eigenvalue)")
    p.add_argument("--replan-stride", type=float, metavar="M", help="request this stride mid-walk")
    p.add_argument("--replan-at-step", type=int, default=d.replan_at_step)
    p.add_argument("--no-eigenvalue", action="store_true",
                   help="skip the step-to-step map estimate")
    bag = p.add_mutually_exclusive_group()
    bag.add_argument("--bag", metavar="DIR",
                     help="record to this bag folder (default runs/<timestamp>/)")
    bag.add_argument("--no-bag", action="store_true", help="do not record")
    def domain_id(text: str):       # --domain-id N|auto: a ROS domain 0-232, or auto
        return text if text == "auto" else arg_type(integer, int, ge=0, le=232)(text)

    p.add_argument("--domain-id", type=domain_id, metavar="N|auto",
                   help="ROS domain of the demo's graph (default: $ROS_DOMAIN_ID; auto: a free "
                   "one, via domain_coordinator)")
    p.add_argument("--namespace", default="", metavar="NS",
                   help="put the robot's nodes and topics under NS (/robot1/joint_states ...; "
                        "its /clock, /tf and /tf_static too: Nav2's multi-robot convention), "
                        "so that several robots share one ROS domain; the bag records NS only")
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("analyze", help="figures and a report of a recorded run")
    p.add_argument("bag", help="rosbag2 folder or .mcap file")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--robot", metavar="NAME|FILE",
                   help="the robot when the bag has no /robot_description (a shipped robot, a "
                        "robot YAML or URDF); with one, its R/K_T^2 and gravity, which a URDF "
                        "lacks (default: the bag's robot; R/K_T^2 = 1)")
    p.add_argument("--namespace", default="", metavar="NS",
                   help="the robot's namespace in the bag (/robot1: its topics are "
                        "/robot1/joint_states ...; biped demo --namespace)")
    p.set_defaults(func=_cmd_analyze)

    p = sub.add_parser("bag", help="bag tools: check a bag (read-only), recover a damaged or "
                       "killed recorder's bag")
    p.add_argument("what", choices=["check", "recover"])
    p.add_argument("args", nargs=argparse.REMAINDER,
                   help="BAG (check) | BAG [--out DIR] [--compression zstd|lz4|none] (recover)")
    p.set_defaults(func=_cmd_bag)

    p = sub.add_parser("replay", help="play a rosbag2 MCAP bag into the graph (as ros2 bag play)")
    p.add_argument("args", nargs=argparse.REMAINDER,
                   help="BAG [--rate X] [--loop] [--start-offset S] [--topics T ...] "
                        "[--clock [HZ]]")
    p.set_defaults(func=_cmd_replay)

    p = sub.add_parser("node",
                       help="run a ROS 2 node (also: ros2 run biped_locomotion <name>_node)")
    p.add_argument("name", choices=sorted(NODES))
    p.add_argument("ros_args", nargs=argparse.REMAINDER, help="e.g. --ros-args -p key:=value")
    p.set_defaults(func=_cmd_node)

    p = sub.add_parser("params", help="every node's parameters as a markdown page "
                                      "(docs/parameters.md)")
    p.add_argument("--output", metavar="FILE", help="write the page here instead of printing it")
    p.set_defaults(func=_cmd_params)
    return parser




def main(argv=None) -> int:
    parser = build_parser()
    args, extras = parser.parse_known_args(argv)
    if extras:
        # a command that hands its arguments on (replay, bag, node) takes options before its
        # positional ones too (`biped replay --rate 2 BAG`): argparse's REMAINDER starts at the
        # first positional, what came before it is "unknown"; put it back in front, in order
        if not isinstance(getattr(args, "args", None), list):
            parser.error(f"unrecognized arguments: {' '.join(extras)}")
        args.args = list(extras) + list(args.args)
    import warnings

    # a warning (e.g. an implausible inertia in a robot file) is one line, like the errors
    warnings.formatwarning = (lambda message, category, *rest:
                              f"biped {args.command}: warning: {message}\n")
    try:
        return int(args.func(args) or 0)
    except UsageError as exc:
        sys.stderr.write(f"biped {args.command}: error: {exc}\n")
        return EXIT_BAD_INPUT
    except (ValueError, OSError) as exc:  # ParamsError and friends name their field; files
        sys.stderr.write(f"biped {args.command}: error: {exc}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
