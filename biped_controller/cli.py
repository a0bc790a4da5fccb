"""The ``biped`` command line: one entry point for every tool of the package.

Bad input exits with code 2 and a one-line message naming the field, never a traceback.
Heavy modules (CasADi models, rclpy) are imported by the sub-command that needs them.
"""
from __future__ import annotations

import argparse
import json
import sys


EXIT_BAD_INPUT = 2


class UsageError(Exception):
    """Bad user input; printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: one line, exit 2
        sys.stderr.write(f"biped: error: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


# ----------------------------------------------------------------------------- model
def _cmd_model(args) -> int:
    from biped_planner.model import default_model, load_params
    from biped_planner.model.dynamics import BipedModel
    from biped_planner.model.urdf import biped_urdf, chain_urdf, shipped_urdf_path

    params = load_params(args.params) if args.params else load_params()
    if args.urdf:
        sys.stdout.write(chain_urdf(params) if args.urdf == "chain" else biped_urdf(params))
        return 0
    model = BipedModel(params) if args.params else default_model()
    summary = {
        "total_mass_kg": model.total_mass,
        "leg_length_m": params.leg_length_m,
        "links": [{"length_m": float(L), "mass_kg": float(mk), "inertia_kgm2": float(i)}
                  for L, mk, i in zip(model.lengths, model.masses, model.inertias)],
        "gravity_mps2": model.gravity,
        "effort_limit_nm": model.effort_limit,
        "velocity_limit_radps": model.velocity_limit,
        "chain_urdf": str(shipped_urdf_path("five_link_chain.urdf")),
        "biped_urdf": str(shipped_urdf_path("biped.urdf")),
    }
    json.dump(summary, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


# ----------------------------------------------------------------------------- nodes
#: ``biped node NAME`` -> module with a ``main(args)`` taking ROS arguments.
NODES = {
    "description": "biped_planner.nodes.description_node",
}


def _cmd_node(args) -> int:
    import importlib

    module = importlib.import_module(NODES[args.name])
    module.main([sys.argv[0]] + list(args.ros_args))
    return 0


# ----------------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="biped", description="Optimal walking of a planar five-link biped "
                     "(Tsujita, Tsuchiya & Kawano 1999) on ROS 2.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("model", help="print the robot model (Table 1) or its URDF")
    p.add_argument("--params", help="robot parameter YAML (default: Table 1)")
    p.add_argument("--urdf", choices=["chain", "biped"], help="print a URDF instead of the summary")
    p.set_defaults(func=_cmd_model)

    p = sub.add_parser("node", help="run a ROS 2 node (also: ros2 run biped_locomotion <name>_node)")
    p.add_argument("name", choices=sorted(NODES))
    p.add_argument("ros_args", nargs=argparse.REMAINDER, help="e.g. --ros-args -p key:=value")
    p.set_defaults(func=_cmd_node)
    return parser




def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except UsageError as exc:
        sys.stderr.write(f"biped {args.command}: error: {exc}\n")
        return EXIT_BAD_INPUT
    except ValueError as exc:  # ParamsError and friends name their field
        sys.stderr.write(f"biped {args.command}: error: {exc}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
