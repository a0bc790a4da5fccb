"""`biped bench impulses`: the four-way table (ideal, no impulse, pulses of 5, 8, 10 ms) runs as
a command, prints every row and column and draws its figure (a 2-step walk per gait and engine:
the plans are cached)."""
import pytest

from biped_controller.app import cli
from biped_controller.app.bench import impulses as bench

#: Every row of the table, by the start of its label (the walk rows once per engine).
PLAN_ROWS = ("J = J_L + J_H", "J_L (pulse: its coil losses included)", "J_H = W sum du^2", "W",
             "max |du| (N m s)", "CoM height range (cm)",
             "plan: peak demanded torque at 1 kHz (N m)", "  ideal: max |du| / 2 ms (N m)",
             "plan: pulse lag bound (mrad)", "plan: CoM vertical velocity at touchdown",
             "plan: zero dynamics' eigenvalue (sigma+/sigma-)^2", "pulse: its coil losses in J_L",
             "  of them w |du|^2 / D", "  as a weight on J_H: W' = W + w / D",
             "  ideal plan at W': J", "  ideal plan at W': max |du| (N m s)")
WALK_ROWS = ("steps walked of 2", "max per-step peak demand (N m)",
             "control periods beyond the limit", "plant substeps at the limit",
             "step period (s), mean", "step period (s), step 2 (the last)",
             "wall time of the walk (s)", "masses, inertias x1.1: steps walked of 2",
             "masses, inertias x0.9: steps walked of 2")


@pytest.mark.bench
def test_the_four_way_table_command_runs(tmp_path, capsys):
    from biped_planner.planner import plan_gait

    before = plan_gait().cost
    png = tmp_path / "impulses.png"
    assert cli.main(["bench", "impulses", "--steps", "2", "--plot", str(png)]) == 0
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    # progress on stderr as each plan and walk starts (the 100-step run takes ~1.5 min)
    assert f"walking pulse bounded ({len(bench.GAITS)} of {len(bench.GAITS)})" in captured.err
    print("\n".join(lines))
    header = next(line for line in lines if line.startswith(" " * bench._LABEL))
    assert [c.strip() for c in header.split("  ") if c.strip()] == [n for n, _ in bench.GAITS]
    assert "cores" in lines[1]                                  # the date / machine line
    assert any(line.startswith("command: biped bench impulses --steps 2") for line in lines)
    rows = PLAN_ROWS + tuple(f"{e}: {r}" for e in bench.ENGINES for r in WALK_ROWS)
    for label in rows:
        row = next((line for line in lines if line.startswith(label)), None)
        assert row is not None, label
        assert len(row[bench._LABEL:].split()) >= len(bench.GAITS), row
    for engine in bench.ENGINES:                                # every gait walked both steps
        walked = next(line for line in lines if line.startswith(f"{engine}: steps walked"))
        assert walked[bench._LABEL:].split() == ["2"] * len(bench.GAITS), walked
    ratio = next(line for line in lines if line.startswith("pulse J vs no-impulse J"))
    assert all(name in ratio for name, _ in bench.GAITS if name.startswith("pulse"))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # plan_gait's planner is left alone (the bench plans on its own Planner)
    assert plan_gait().cost == pytest.approx(before, rel=1e-6)
