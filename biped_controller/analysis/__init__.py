"""Analysis of a recorded run: figures and a report from a rosbag2 (MCAP) bag of a walk.

``analyze_bag(bag, out_dir)`` reads the bag (a rosbag2 folder or one ``.mcap`` file; CDR
messages with ``ros2msg`` schemas, decoded by ``mcap_ros2``: no ROS installation, no rclpy),
writes PNG figures (matplotlib, Agg canvas, no pyplot state), ``report.md`` and
``report.json``, and returns the report as a dict.

The package, in the order of the data (all times are header stamps, i.e. sim time):

* :mod:`.read`: the bag's decoded messages, streamed one at a time with every chunk's CRC
  checked (:class:`BagData`, :func:`read_bag`); the bag's ``/robot_description``, read first
  (:func:`~.read.read_description`).
* :mod:`.robot`: the robot the bag is analysed with: the model and the joints' names and signs
  from its ``/robot_description`` (else an explicit ``robot``; neither: refused, never Table 1
  silently).
* :mod:`.run`: the run data (:class:`~.run.RunData`), built as the messages stream by (no
  message kept but the plans): one series per topic
  (``/joint_states``, ``/biped/contact``, ``/biped/command``, ``/biped/walker_state``,
  ``/biped/gait_plan``), sorted by header stamp, and the chain coordinates of each joint state
  with the stance leg in force.
* :mod:`.metrics`: free functions of the run data returning the steps, falls, plans,
  tracking, efforts, energy, costs and the torque demand per step; its docstring says what
  comes from where (steps and strides from ``/biped/contact``, energy and J_L from the
  commands' efforts times the measured joint rates, J_H from the commands' switch impulses,
  the plan's numbers from ``/biped/gait_plan``, the demanded torques from
  ``/biped/walker_state``, ...).
* :mod:`.figures`: one function per figure (:data:`FIGURES`); its docstring says what each
  draws from which topic.
* :mod:`.report`: the report dict (report.json), ``report.md`` and the terminal summary.

A missing topic skips what needs it; the report says what is missing and what was skipped.
A damaged bag (a truncated file, a chunk that fails its CRC check) is analysed for what it
holds: its readable part; the damage is a problem line of the report, at the top of
``report.md`` and in :func:`summary_lines` (the terminal's summary).
"""
from __future__ import annotations

import json
import warnings
from pathlib import Path

from biped_controller.bags.files import BagError, bag_files
from biped_planner.fileio import write_text_atomic

from . import metrics
from .figures import FIGURES, draw_figures
from .read import TOPICS, BagData, read_bag, read_description
from .report import RunMetrics, build_report, markdown_lines, summary_lines
from .robot import analysis_robot
from .run import run_data

__all__ = ["analyze_bag", "read_bag", "bag_files", "summary_lines", "BagError", "BagData",
           "TOPICS", "FIGURES"]


def analyze_bag(bag_path, out_dir, *, robot=None, model=None,
                frame_period_s: float = 0.1, namespace: str = "") -> dict:
    """Analyse a recorded walk; write figures, ``report.md`` and ``report.json`` to out_dir.

    bag_path: a rosbag2 folder or a ``.mcap`` file. The robot (the kinematics, the CoM, the
    mass of the COT, the R/K_T^2 weights of J_L, the joints' names and signs in the messages)
    is the bag's ``/robot_description``; robot (a shipped name, a robot YAML or URDF: ``biped
    analyze --robot``) is used without one, and gives R/K_T^2 and gravity, which a URDF lacks
    (:mod:`.robot`; a disagreement is one warning, the bag's robot is used). model: a BipedModel
    to use instead for the numbers. frame_period_s: time between the frames of the stick
    figure (s). namespace: the robot's (``/robot1``: its topics are ``/robot1/joint_states``
    ...; ``biped demo --namespace``).
    Returns the report (the content of report.json): "robot" (where the robot comes from, its
    robot_id, mass, ...), "steps" (steps walked), "figures" (written files), "skipped_figures"
    (name -> why), "missing_topics", "problems" (what could not be read: a damaged bag is
    analysed for its readable part), ... . Raises :class:`BagError` when the bag cannot be
    read at all, FieldError (naming ``/robot_description``) when the bag has no robot
    description and neither robot nor model is given, ParamsError for a bad robot: all before
    out_dir is made. Warnings (a robot that disagrees with the bag's) are also
    ``warnings.warn``-ed, one line each."""
    bag = read_bag(bag_path, namespace=namespace)
    chosen = analysis_robot(read_description(bag), robot, model)
    for line in chosen.warnings:
        warnings.warn(line, stacklevel=2)
    run = run_data(bag, chosen.joints)   # streams the bag: its counts and problems are now known
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model = chosen.model
    plan_from_msg = metrics.plan_reader()
    steps = metrics.steps(run)
    plans = metrics.plans(run, model, plan_from_msg)
    efforts = metrics.efforts(run)
    tracking = metrics.tracking(run)
    results = RunMetrics(
        time_range_s=metrics.time_range(run), steps=steps, fall=metrics.fall(run), plans=plans,
        tracking=tracking, efforts=efforts,
        energy=metrics.energy(run, efforts, steps, plans, model),
        costs=metrics.costs(run, efforts, steps, plans, model),
        torque_demand=metrics.torque_demand(run, model))
    present = set(bag.decoded)
    figures, skipped = draw_figures(out, present, run, steps, plans, tracking, model,
                                    float(frame_period_s), results.torque_demand)
    rep = build_report(bag_path, bag, run, out, results, figures, skipped,
                       plans_evaluated=plan_from_msg is not None, robot=chosen)
    write_text_atomic(out / "report.json", json.dumps(rep, indent=1, allow_nan=False))
    write_text_atomic(out / "report.md", "\n".join(markdown_lines(rep)) + "\n")
    return rep
