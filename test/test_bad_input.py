"""Every bad input is refused the same way, before any work: exit code 2, one line on stderr
that names the field, no traceback, nothing written. A table of bad arguments for every `biped`
subcommand, and of bad node parameters (in-process through the formatter of the node
executables, plus one executable per node in a subprocess)."""
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ros_env

#: (arguments, the field the one line must name). {tmp} is the test's own empty folder.
CLI_CASES = [
    (["plan", "--period", "-1"], "period_s"),
    (["plan", "--period", "1e-7"], "period_s"),
    (["plan", "--modes", "0"], "modes"),
    (["plan", "--modes", "5"], "modes"),
    (["plan", "--stride", "nan"], "stride_m"),
    (["plan", "--method", "x"], "method"),
    (["plan", "--torso", "rigid"], "torso"),
    (["plan", "--nodes", "4"], "nodes"),
    (["plan", "--multi-start", "-1"], "multi_start"),
    (["plan", "--robot", "{tmp}/missing.yaml"], "robot"),
    (["plan", "--robot", "nobody"], "robot"),
    (["plan", "--robot", "{tmp}/robot.urdf"], "robot"),
    (["plan", "--json", "/dev/null/plan.json"], "json"),
    (["plan", "--plot", "{tmp}"], "plot"),
    (["model", "--robot", "{tmp}/missing.yaml"], "robot"),
    (["model", "--urdf", "bogus"], "urdf"),
    (["model", "--mjcf", "{tmp}"], "mjcf"),
    (["model", "--mjcf", "/dev/null/biped.xml"], "mjcf"),
    (["model", "--mjcf", "{tmp}/biped.xml", "--robot", "nobody"], "robot"),
    (["plan", "--impulse-model", "pulse", "--no-impulse"], "impulse_model"),
    (["plan", "--impulse-model", "pulse", "--pulse-duration", "0.1"], "pulse_duration_s"),
    (["plan", "--pulse-duration", "-1"], "pulse_duration_s"),
    (["plan", "--max-zero-dynamics-eigenvalue", "-0.5"], "max_zero_dynamics_eigenvalue"),
    (["plan", "--max-zero-dynamics-eigenvalue", "0.6", "--method", "collocation"],
     "max_zero_dynamics_eigenvalue"),
    (["demo", "--max-zero-dynamics-eigenvalue", "nan"], "max_zero_dynamics_eigenvalue"),
    (["figures", "--out", "{tmp}/figs", "--weights", "abc"], "weights"),
    (["figures", "--out", "{tmp}/figs", "--weights", ""], "weights"),
    (["figures", "--out", "{tmp}/figs", "--weights", "1,-1"], "weights"),
    (["bench", "recorder", "--rates", "0"], "rates"),
    (["bench", "recorder", "--rates", "-100"], "rates"),
    (["bench", "recorder", "--duration", "-1"], "duration"),
    (["bench", "loop", "--steps", "0"], "steps"),
    (["bench", "engines", "--steps", "3"], "steps"),
    (["bench", "engines", "--plot", "{tmp}/engines.txt"], "plot"),
    (["bench", "engines", "--plot", "/dev/null/engines.png"], "plot"),
    (["bench", "impulses", "--steps", "0"], "steps"),
    (["bench", "impulses", "--plot", "{tmp}/impulses.txt"], "plot"),
    (["bench", "memory", "--walk-steps", "0"], "walk-steps"),
    (["bench", "planner", "--repeats", "0"], "repeats"),
    (["bench", "replay"], "bag"),
    (["bench", "replay", "--bag", "{tmp}/none", "--rate", "nan"], "rate"),
    (["demo", "--steps", "0"], "steps"),
    (["demo", "--robot", "nobody"], "robot"),
    (["demo", "--steps", "99999999999999999999"], "steps"),
    (["demo", "--stride", "-1"], "stride_m"),
    (["demo", "--period", "0"], "period_s"),
    (["demo", "--mass-scale", "0"], "mass_scale"),
    (["demo", "--mass-seed", "-1"], "mass_seed"),
    (["demo", "--mass-scale", "1.1", "--mass-seed", "3"], "mass_scale"),
    (["demo", "--push", "nan"], "push_ns"),
    (["demo", "--push-time", "-1"], "push_time_s"),
    (["demo", "--push-time", "nan"], "push_time_s"),
    (["demo", "--replan-at-step", "-1"], "replan_at_step"),
    (["demo", "--mode", "fast"], "mode"),
    (["demo", "--pace", "slow"], "pace"),
    (["demo", "--engine", "foo"], "engine"),
    (["demo", "--bag", "{tmp}/bag", "--no-bag"], "bag"),
    (["demo", "--no-bag", "--json", "/dev/null/out.json"], "json"),
    (["analyze", "{tmp}/none", "--out", "{tmp}/out"], "none"),
    (["bag", "recover", "{tmp}/none"], "none"),
    (["bag", "check", "{tmp}/none"], "none"),
    (["replay", "{tmp}/none"], "none"),
    (["replay", "{tmp}/none", "--rate", "nan"], "rate"),
    (["replay", "{tmp}/none", "--start-offset", "nan"], "start-offset"),
    (["replay", "{tmp}/none", "--clock", "0"], "--clock"),
    (["replay", "{tmp}/none", "--clock", "-1"], "--clock"),
    (["replay", "{tmp}/none", "--clock", "-inf"], "--clock"),
    (["replay", "{tmp}/none", "--clock", "nan"], "--clock"),
    (["replay", "{tmp}/none", "--clock", "inf"], "--clock"),
    (["replay", "{tmp}/none", "--clock", "fast"], "--clock"),
    (["replay", "{tmp}/none", "--clock", "1e5"], "--clock"),
    (["node", "walker"], "name"),
]


@pytest.mark.parametrize("argv, field", CLI_CASES, ids=[" ".join(a) for a, _ in CLI_CASES])
def test_cli_refuses_bad_arguments_in_one_line(argv, field, tmp_path, domain):
    work = tmp_path / "work"
    work.mkdir()
    args = [a.format(tmp=work) for a in argv]
    r = subprocess.run([sys.executable, "-m", "biped_controller.app.cli", *args],
                       capture_output=True, text=True, timeout=120, cwd=work,
                       env=ros_env(domain))
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert r.returncode == 2, (r.returncode, r.stdout[-500:], r.stderr[-2000:])
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert "error" in lines[0] and field in lines[0], lines[0]
    assert sorted(p.name for p in work.iterdir()) == [], "something was written"


def _node_cases():
    from rclpy.parameter import Parameter as P

    from biped_controller.nodes.controller_node import ControllerNode
    from biped_controller.nodes.plant_node import PlantNode
    from biped_controller.nodes.recorder_node import RecorderNode
    from biped_controller.nodes.replay_node import ReplayNode
    from biped_planner.nodes.description_node import DescriptionNode
    from biped_planner.nodes.planner_node import PlannerNode
    from biped_planner.nodes.state_publisher_node import StatePublisherNode

    quiet = [P("plan_at_startup", value=False)]
    return [
        (StatePublisherNode, [P("publish_frequency_hz", value=0.0)], "publish_frequency_hz"),
        (PlannerNode, quiet + [P("nodes", value="abc")], "nodes"),
        (PlannerNode, quiet + [P("nodes", value=0)], "nodes"),
        (PlannerNode, quiet + [P("stride_m", value="abc")], "stride_m"),
        (PlannerNode, quiet + [P("markers_rate_hz", value=0.0)], "markers_rate_hz"),
        (PlannerNode, quiet + [P("trajectory_rate_hz", value=0.0)], "trajectory_rate_hz"),
        (PlannerNode, quiet + [P("period_s", value=-0.6)], "period_s"),
        (PlannerNode, quiet + [P("method", value="nonsense")], "method"),
        (PlannerNode, quiet + [P("stride_m", value=-1.0)], "stride_m"),
        (PlannerNode, quiet + [P("reach_min", value=0.995)], "reach_min"),
        (DescriptionNode, [P("urdf", value="both")], "urdf"),
        (ControllerNode, [P("mode", value="bogus")], "mode"),
        (ControllerNode, [P("kp", value=[1.0, 2.0])], "kp"),
        (ControllerNode, [P("state_timeout_s", value=-1.0)], "state_timeout_s"),
        (ControllerNode, [P("adjust.gain", value=-1.0)], "adjust.gain"),
        (ControllerNode, [P("adjust.stride_max_m", value=0.01)], "adjust.stride_max_m"),
        (PlantNode, [P("control_period_s", value=0.0)], "control_period_s"),
        (PlantNode, [P("mass_factors", value=[1.0, -1.0])], "mass_factors"),
        (PlantNode, [P("delay_periods", value=-1)], "delay_periods"),
        (PlantNode, [P("observer_rate_hz", value=2000.0)], "observer_rate_hz"),
        (PlantNode, [P("mu", value="high")], "mu"),
        (PlantNode, [P("pace", value="slow")], "pace"),
        (PlantNode, [P("engine", value="bullet")], "engine"),
        (PlantNode, [P("mujoco_solimp", value=[0.9, 1.2, 1e-3, 0.5, 2.0])], "mujoco_solimp"),
        (PlantNode, [P("engine", value="mujoco"), P("control_period_s", value=1.5e-3),
                     P("mujoco_timestep_s", value=4e-4)], "control_period_s"),
        (RecorderNode, [P("chunk_size", value=0)], "chunk_size"),
        (RecorderNode, [P("queue_depth", value=-1)], "queue_depth"),
        (RecorderNode, [P("compression", value="gzip")], "compression"),
        (RecorderNode, [P("regex", value="(unclosed")], "regex"),
        (ReplayNode, [], "bag"),
        (ReplayNode, [P("bag", value="/no/such/bag")], "bag"),
        (ReplayNode, [P("bag", value="/no/such/bag"), P("clock_publish_frequency_hz", value=-1.0)],
         "clock_publish_frequency_hz"),
        (ReplayNode, [P("bag", value="/no/such/bag"),
                      P("clock_publish_frequency_hz", value=float("nan"))],
         "clock_publish_frequency_hz"),
    ]


def test_node_parameters_are_refused_naming_the_parameter(ros, tmp_path, monkeypatch):
    """In-process, through the formatter the executables use (run_node's): every case is a
    ValueError/OSError naming the parameter, or an rclpy parameter exception formatted so."""
    from rclpy.exceptions import ParameterException

    from biped_planner.ros.runtime import parameter_error

    monkeypatch.chdir(tmp_path)                      # the recorder's default bag folder
    wrong = []
    for node_class, overrides, field in _node_cases():
        try:
            ros.add(node_class(context=ros.context, parameter_overrides=overrides))
        except ParameterException as exc:
            line = parameter_error(exc)
        except (ValueError, OSError) as exc:
            line = str(exc)
        else:
            line = "(accepted)"
        if not (line.startswith(f"{field}: ") or f" {field}" in line) or "\n" in line:
            wrong.append((node_class.__name__, field, line))
    assert wrong == []
    assert list(tmp_path.iterdir()) == []


NODE_EXECUTABLE_CASES = [
    ("biped_planner.nodes.planner_node", ["-p", "nodes:=abc"], "nodes"),
    ("biped_planner.nodes.planner_node", ["-p"], "-p"),
    ("biped_planner.nodes.description_node", ["-p", "urdf:=both"], "urdf"),
    ("biped_planner.nodes.state_publisher_node", ["-p", "publish_frequency_hz:=-50.0"],
     "publish_frequency_hz"),
]


@pytest.mark.parametrize("module, params, field", NODE_EXECUTABLE_CASES,
                         ids=[f"{m.rsplit('.', 1)[1]} {' '.join(p)}"
                              for m, p, _ in NODE_EXECUTABLE_CASES])
def test_node_executables_refuse_in_one_line(module, params, field, domain, tmp_path):
    r = subprocess.run([sys.executable, "-m", module, "--ros-args", *params],
                       capture_output=True, text=True, timeout=120, env=ros_env(domain),
                       cwd=tmp_path)
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith(module.rsplit(".", 1)[1] + ": error: ") and field in lines[0]
    assert list(Path(tmp_path).iterdir()) == []


@pytest.mark.parametrize("argv", [["--rate", "2", "BAG", "--loop"], ["BAG", "--rate", "2"],
                                  ["--clock", "--loop", "BAG"],
                                  ["--loop", "BAG", "--clock", "100"]])
def test_replay_takes_its_options_before_or_after_the_bag(argv, monkeypatch):
    """`biped replay --rate 2 BAG` as `ros2 bag play` takes it: the options reach the replay,
    in order, wherever they stand (argparse's REMAINDER alone refused options before BAG)."""
    import biped_controller.app.replay as replay
    from biped_controller.app import cli

    seen = []
    monkeypatch.setattr(replay, "main", lambda args: seen.append(list(args)) or 0)
    assert cli.main(["replay", *argv]) == 0
    assert seen == [argv]


def test_an_unknown_option_of_a_command_without_pass_through_is_refused(capsys):
    from biped_controller.app import cli

    with pytest.raises(SystemExit) as exc:
        cli.main(["plan", "--bogus"])
    assert exc.value.code == 2 and "unrecognized arguments: --bogus" in capsys.readouterr().err
