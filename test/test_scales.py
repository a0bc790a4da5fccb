"""Defaults carried from the paper's robot to any other by dynamic similarity (issue 10,
item 5): exactly Table 1's for Table 1, and the x2 robot's in the ratios its units give."""
import dataclasses
import math

import pytest

from biped_controller.control.config import ControllerConfig
from biped_controller.control.gait_adjust import AdjustConfig
from biped_controller.sim.config import PlantConfig
from biped_controller.sim.exact_engine import ExactPlant
from biped_planner.gait import GaitSpec
from biped_planner.model import scales
from biped_planner.model.params import load_robot

SCALED = (GaitSpec, ControllerConfig, AdjustConfig)


@pytest.mark.parametrize("cls", SCALED)
def test_table1_keeps_its_defaults_exactly(cls):
    carried = scales.for_robot(cls, dataclasses.replace(load_robot("table1"), default_gait=()))
    assert carried == cls()                        # bit for bit: every ratio is exactly 1.0


def test_the_x2_robot_gets_the_defaults_in_its_own_units():
    """table1_x2: lengths x2, masses x8 (time x sqrt 2). The expected factors are written out
    here from the dimensions, not computed by the code under test."""
    x2 = dataclasses.replace(load_robot("table1_x2"), default_gait=())
    r2 = math.sqrt(2.0)
    expected = {
        GaitSpec: {"stride_m": 2, "period_s": r2, "impulse_weight": 1 / r2,
                   "swing_height_m": 2, "touchdown_speed_mps": r2, "pulse_duration_s": r2},
        ControllerConfig: {"kp": 1 / 2, "kd": 1 / r2, "pd_kp": 8 * 4 / 2, "pd_kd": 8 * 4 / r2,
                           "safe_damping": 8 * 4 / r2, "max_switch_impulse_nms": 8 * 4 / r2},
        AdjustConfig: {"stride_min_m": 2, "stride_max_m": 2, "period_min_s": r2,
                       "period_max_s": r2, "stride_threshold_m": 2, "period_threshold_s": r2},
    }
    for cls, factors in expected.items():
        base, carried = cls(), scales.for_robot(cls, x2)
        for name in dataclasses.fields(cls):
            value, want = getattr(carried, name.name), getattr(base, name.name)
            factor = factors.get(name.name, 1)     # the rest is the same for every robot
            if isinstance(want, tuple):
                assert value == pytest.approx([w * factor for w in want], rel=1e-12), name.name
            elif isinstance(want, float):
                assert value == pytest.approx(want * factor, rel=1e-12), name.name
            else:
                assert value == want, name.name


@pytest.mark.parametrize("cls", SCALED)
def test_every_default_with_a_unit_is_carried_to_the_robot(cls):
    """A field named in SI units (length, time, speed, torque, impulse) is robot-specific:
    it must have a dimension in ROBOT_SCALED, or the next robot would get Table 1's number."""
    units = ("_m", "_s", "_mps", "_nm", "_nms", "_radps")
    unit_fields = {f.name for f in dataclasses.fields(cls) if f.name.endswith(units)}
    assert unit_fields <= set(cls.ROBOT_SCALED), unit_fields - set(cls.ROBOT_SCALED)


def test_the_plants_fall_thresholds_are_in_the_robots_units():
    table1 = ExactPlant(PlantConfig(compile=False)).fall_thresholds
    assert table1 == {"hip_min_height_m": 0.2, "head_min_height_m": 0.05,
                      "knee_min_height_m": 0.0, "max_joint_rate_radps": 100.0}
    x2 = ExactPlant(PlantConfig(robot="table1_x2", compile=False)).fall_thresholds
    assert x2["hip_min_height_m"] == pytest.approx(0.4, rel=1e-12)
    assert x2["max_joint_rate_radps"] == pytest.approx(100.0 / math.sqrt(2), rel=1e-12)
