"""The one value checker (biped_planner/checks.py) and the configs that use it: any value is
either accepted unchanged or refused with one line that starts with the field's name; the
command line says the same through arg_type."""
import argparse
import math

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from biped_planner import checks
from biped_planner.gait import GaitSpec, GaitSpecError, PlannerOptions
from biped_planner.model.params import load_params

ANYTHING = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=5),
                     st.lists(st.floats(), max_size=3))
ROBOT = load_params()


@settings(max_examples=300, deadline=None)
@given(value=ANYTHING, low=st.floats(-10, 10))
@example(value=2 ** 53 + 1, low=0.0)        # an int a float cannot hold: taken as the nearest
def test_number_accepts_exactly_finite_reals_within_the_bound(value, low):
    real = (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))
    try:
        got = checks.number("speed_mps", value, gt=low)
    except checks.FieldError as exc:
        message = str(exc)
        assert message.startswith("speed_mps: ") and "\n" not in message
        assert not (real and value > low)
    else:
        assert real and value > low and got == float(value) and isinstance(got, float)


@settings(max_examples=200, deadline=None)
@given(values=st.lists(st.floats(), max_size=7))
def test_numbers_names_the_field_and_keeps_good_vectors(values):
    ok = len(values) == 5 and all(math.isfinite(v) and v > 0 for v in values)
    try:
        got = checks.numbers("mass_factors", values, length=5, gt=0)
    except checks.FieldError as exc:
        assert str(exc).startswith("mass_factors: ") and not ok
    else:
        assert ok and got == tuple(values)


SPEC_FIELDS = [f for f in GaitSpec.__dataclass_fields__ if f != "request_id"]


@settings(max_examples=300, deadline=None)
@given(field=st.sampled_from(SPEC_FIELDS), value=ANYTHING)
def test_a_bad_gait_field_is_named(field, value):
    spec = GaitSpec().replace(**{field: value})
    try:
        assert spec.validated(ROBOT) is spec
    except GaitSpecError as exc:
        assert str(exc).startswith(f"{field}: "), (field, value, str(exc))


def test_planner_options_name_their_field():
    assert PlannerOptions().validated() == PlannerOptions()
    for field, value in (("nodes", 4), ("mu", -0.1), ("reach_min", 0.995), ("hessian", "bfgs"),
                         ("hip_height_max", 0.1)):
        with pytest.raises(checks.FieldError, match=f"^{field}: "):
            PlannerOptions(**{field: value}).validated()


def test_arg_type_is_the_same_check_for_argparse():
    parser = argparse.ArgumentParser(prog="t", exit_on_error=False)
    parser.add_argument("--steps", type=checks.arg_type(checks.integer, int, ge=1))
    assert parser.parse_args(["--steps", "3"]).steps == 3
    for bad, why in (("0", "must be an integer >= 1, got 0"), ("x", "cannot read 'x' as int")):
        with pytest.raises(argparse.ArgumentError, match=why):
            parser.parse_args(["--steps", bad])
