"""Parameter files: Table 1 by default, overridable, bad files fail naming the key."""
import copy

import pytest
import yaml

from biped_planner.model import BipedModel, ParamsError, load_params
from biped_planner.model.params import default_params_path, params_from_dict


def _tree():
    return yaml.safe_load(default_params_path().read_text())


def test_table1_defaults():
    p = load_params()
    assert (p.shank.length_m, p.shank.mass_kg, p.shank.inertia_kgm2) == (0.20, 1.5, 5.0e-3)
    assert (p.thigh.length_m, p.thigh.mass_kg, p.thigh.inertia_kgm2) == (0.20, 2.0, 7.0e-3)
    assert (p.torso.length_m, p.torso.mass_kg, p.torso.inertia_kgm2) == (0.30, 5.0, 1.0e-2)
    assert p.gravity_mps2 == 9.81
    assert p.total_mass_kg == pytest.approx(12.0)
    assert p.r_over_kt2 == (1.0, 1.0, 1.0, 1.0)


def test_override_file_changes_the_model(tmp_path):
    tree = _tree()
    tree["links"]["torso"]["mass_kg"] = 7.0
    path = tmp_path / "heavy.yaml"
    path.write_text(yaml.safe_dump(tree))
    model = BipedModel(load_params(path))
    assert model.total_mass == pytest.approx(14.0)


@pytest.mark.parametrize("mutate, key", [
    (lambda t: t["links"]["thigh"].__setitem__("mass_kg", -2.0), "links.thigh.mass_kg"),
    (lambda t: t["links"]["shank"].pop("inertia_kgm2"), "links.shank.inertia_kgm2"),
    (lambda t: t["links"].pop("torso"), "links.torso"),
    (lambda t: t.pop("gravity_mps2"), "gravity_mps2"),
    (lambda t: t["actuators"]["r_over_kt2"].__setitem__("swing_knee", "one"),
     "actuators.r_over_kt2.swing_knee"),
    (lambda t: t["limits"].__setitem__("effort_nm", float("nan")), "limits.effort_nm"),
    (lambda t: t.__setitem__("colour", "red"), "colour"),
])
def test_bad_parameters_name_the_key(mutate, key):
    tree = copy.deepcopy(_tree())
    mutate(tree)
    with pytest.raises(ParamsError) as err:
        params_from_dict(tree)
    assert str(err.value).startswith(key + ":")


def test_bad_file_is_reported(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("links: [unclosed")
    with pytest.raises(ParamsError, match="not valid YAML"):
        load_params(path)
    with pytest.raises(ParamsError, match="cannot read"):
        load_params(tmp_path / "missing.yaml")


def test_mismatch_factors_scale_links():
    p = load_params().with_factors(mass_factors=[1.1] * 5, inertia_factors=[0.9] * 5)
    assert p.total_mass_kg == pytest.approx(13.2)
    assert p.chain_links()[2].inertia_kgm2 == pytest.approx(0.009)
    with pytest.raises(ParamsError, match="mass_factors"):
        load_params().with_factors(mass_factors=[1.0, 1.0, -1.0, 1.0, 1.0])
