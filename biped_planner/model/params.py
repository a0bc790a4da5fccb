"""Physical parameters of the five-link biped (Table 1 of Tsujita et al. 1999).

The defaults live in ``data/robots/table1.yaml``; :func:`load_params` reads that file or an
override and validates every key. A bad file raises :class:`ParamsError` whose message
names the offending key (e.g. ``links.thigh.mass_kg: must be > 0, got -2.0``).

The robot has two identical legs (shank, thigh) and a torso. In the stance-foot-rooted
chain the links are, in the paper's numbering:
1 stance shank, 2 stance thigh, 3 torso, 4 swing thigh, 5 swing shank.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import warnings
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

import yaml

from .. import checks
from .joints import ACTUATED_JOINTS

if TYPE_CHECKING:                      # the URDF reader is imported only when a URDF is read
    from .urdf_read import UrdfJoints

#: The physical knee's default position limits (rad): straight (0) to folded (pi): no limit
#: beyond the model's own (the knee bends forward).
KNEE_LIMITS_RAD = (0.0, math.pi)
#: Link kinds in chain order (paper's links 1..5).
CHAIN_LINK_KINDS = ("shank", "thigh", "torso", "thigh", "shank")
LINK_KINDS = ("shank", "thigh", "torso")


class ParamsError(checks.FieldError):
    """A parameter file is malformed; the message starts with the offending key."""


@dataclasses.dataclass(frozen=True)
class Link:
    """One rigid link: length (m), mass (kg), inertia about its CoM on the sagittal axis, and
    the CoM's distance along the link from the link's joint nearer the hip (the knee for the
    shank, the hip for thigh and torso; None: mid-length)."""

    length_m: float
    mass_kg: float
    inertia_kgm2: float
    com_m: float | None = None

    @property
    def com_from_hip_side_m(self) -> float:
        """The CoM's distance from the joint nearer the hip (m; mid-length when not given)."""
        return 0.5 * self.length_m if self.com_m is None else self.com_m


@dataclasses.dataclass(frozen=True)
class RobotParams:
    """Validated robot data. Per-link values for the chain are given by :meth:`chain_links`."""

    gravity_mps2: float
    shank: Link
    thigh: Link
    torso: Link
    r_over_kt2: tuple[float, float, float, float]  # stance_knee, stance_hip, swing_hip, swing_knee
    effort_limit_nm: float
    velocity_limit_radps: float
    #: Reflected rotor inertia of the hip and the knee motors (kg m^2, on the joint's own
    #: rate; 0: none). Both legs alike (a motor is the stance leg's and the swing leg's in turn).
    rotor_inertia_kgm2: tuple[float, float] = (0.0, 0.0)           # hip, knee
    #: The physical knee's position limits (rad, flexion positive: 0 is the straight leg).
    knee_limits_rad: tuple[float, float] = KNEE_LIMITS_RAD
    #: Multiplicative factors on mass and inertia of each chain link 1..5 (model mismatch);
    #: 1.0 for the nominal model. They are applied by :meth:`chain_links`.
    mass_factors: tuple[float, float, float, float, float] = (1.0,) * 5
    inertia_factors: tuple[float, float, float, float, float] = (1.0,) * 5
    #: The robot file's default gait: ((GaitSpec field, value), ...) for the fields it gives
    #: (:data:`DEFAULT_GAIT_KEYS`); the rest are GaitSpec's defaults.
    default_gait: tuple = ()

    def link(self, kind: str) -> Link:
        """The nominal link of a kind (shank, thigh or torso)."""
        return {"shank": self.shank, "thigh": self.thigh, "torso": self.torso}[kind]

    def chain_links(self) -> tuple[Link, ...]:
        """The five chain links (paper's 1..5) with the mismatch factors applied."""
        out = []
        for kind, fm, fi in zip(CHAIN_LINK_KINDS, self.mass_factors, self.inertia_factors,
                                strict=True):
            base = self.link(kind)
            out.append(dataclasses.replace(base, mass_kg=base.mass_kg * fm,
                                           inertia_kgm2=base.inertia_kgm2 * fi))
        return tuple(out)

    @property
    def total_mass_kg(self) -> float:
        """Mass of the five chain links with the mismatch factors (kg)."""
        return sum(link.mass_kg for link in self.chain_links())

    @property
    def leg_length_m(self) -> float:
        """Shank plus thigh (m): the longest span of a leg."""
        return self.shank.length_m + self.thigh.length_m

    @property
    def impulse_scale_ns(self) -> float:
        """m sqrt(g l) (N s): the robot's natural impulse (total mass with the mismatch
        factors, l the leg length); :func:`impulse_scale` of its numbers."""
        return impulse_scale(self.total_mass_kg, self.gravity_mps2, self.leg_length_m)

    @property
    def max_swing_foot_speed_mps(self) -> float:
        """The fastest the swing foot can move relative to the stance foot with every joint
        within the speed limit (m/s): absolute link rates add up joint rates along the chain
        (|phi_i'| <= i v_max), and the foot's speed is at most sum L_i |phi_i'| over the links
        between the feet (1, 2, 4, 5). A step needs 2 S / t_f on average: a period below
        2 S / this is impossible, whatever the planner does."""
        shank, thigh = self.shank.length_m, self.thigh.length_m
        return self.velocity_limit_radps * (1 * shank + 2 * thigh + 4 * thigh + 5 * shank)

    @property
    def robot_id(self) -> str:
        """The robot's identity: sha256 of the nominal robot's numbers (:meth:`to_dict`
        without the default gait, as JSON with sorted keys), first 16 hex digits. The mismatch
        factors and the default gait do not change it (a plant with x1.1 masses is still this
        robot; a gait is not the robot)."""
        tree = {k: v for k, v in self.to_dict().items() if k != "default_gait"}
        text = json.dumps(tree, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def with_factors(self, mass_factors=None, inertia_factors=None) -> "RobotParams":
        """A copy with per-chain-link mass / inertia factors (plant model mismatch)."""
        mf = self.mass_factors if mass_factors is None else mass_factors
        inf = self.inertia_factors if inertia_factors is None else inertia_factors
        mf = checks.numbers("mass_factors", mf, length=5, gt=0, error=ParamsError)
        inf = checks.numbers("inertia_factors", inf, length=5, gt=0, error=ParamsError)
        return dataclasses.replace(self, mass_factors=mf, inertia_factors=inf)

    def to_dict(self) -> dict[str, Any]:
        """The parameters in the YAML file's layout (round-trips through
        :func:`params_from_dict`)."""
        return {
            "gravity_mps2": self.gravity_mps2,
            "links": {k: {f: v for f, v in dataclasses.asdict(self.link(k)).items()
                          if v is not None} for k in LINK_KINDS},
            "actuators": {
                "r_over_kt2": dict(zip(ACTUATED_JOINTS, self.r_over_kt2, strict=True)),
                **({"rotor_inertia_kgm2": dict(zip(ROTOR_KEYS, self.rotor_inertia_kgm2,
                                                   strict=True))}
                   if any(self.rotor_inertia_kgm2) else {})},
            "limits": {"effort_nm": self.effort_limit_nm,
                       "velocity_radps": self.velocity_limit_radps,
                       **({"knee_rad": list(self.knee_limits_rad)}
                          if self.knee_limits_rad != KNEE_LIMITS_RAD else {})},
            **({"default_gait": dict(self.default_gait)} if self.default_gait else {}),
        }


def impulse_scale(total_mass_kg, gravity_mps2, leg_length_m):
    """m sqrt(g l) (N s), for numbers or CasADi symbols (the planner's NLP uses it with the
    robot's parameters)."""
    return total_mass_kg * (gravity_mps2 * leg_length_m) ** 0.5


def leg_span2(shank_m, thigh_m, knee_flexion_rad, cos=math.cos):
    """The squared span (m^2) of a leg whose knee is flexed by ``knee_flexion_rad``
    (0: straight): a^2 + b^2 + 2ab cos(kappa), decreasing in kappa on [0, pi]; for numbers or,
    with ``cos=casadi.cos``, CasADi symbols (the planner's NLP bounds the spans with it)."""
    return shank_m ** 2 + thigh_m ** 2 + 2 * shank_m * thigh_m * cos(knee_flexion_rad)


def drawn_params(seed: int, spread: float = 0.3, base: RobotParams | None = None) -> RobotParams:
    """A robot never seen before: ``base`` (default Table 1) with every link kind's length,
    mass and inertia multiplied by a factor drawn uniformly in [1 - spread, 1 + spread]
    (numpy's default generator seeded with ``seed``)."""
    import numpy as np

    rng = np.random.default_rng(seed)
    base = base if base is not None else load_params()

    def draw(link: Link) -> Link:
        f = rng.uniform(1 - spread, 1 + spread, 3)
        com = None if link.com_m is None else float(link.com_m * f[0])
        return Link(float(link.length_m * f[0]), float(link.mass_kg * f[1]),
                    float(link.inertia_kgm2 * f[2]), com)

    return dataclasses.replace(base, shank=draw(base.shank), thigh=draw(base.thigh),
                               torso=draw(base.torso))


def _number(tree: Mapping[str, Any], key: str, path: str) -> float:
    """The number > 0 at ``tree[key]`` (``path`` names it in errors)."""
    if not isinstance(tree, Mapping):
        raise ParamsError(f"{path.rsplit('.', 1)[0]}: must be a mapping, got {type(tree).__name__}")
    if key not in tree:
        raise ParamsError(f"{path}: missing key")
    return checks.number(path, tree[key], gt=0, error=ParamsError)


#: Keys of a link in a robot file (com_m optional).
LINK_KEYS = ("length_m", "mass_kg", "inertia_kgm2", "com_m")


def _link(tree: Mapping[str, Any], path: str) -> Link:
    """One link of a robot file, validated (``path`` names it in errors). An inertia whose
    radius of gyration exceeds the link's length is implausible for a link of that length: a
    warning, not a refusal (a link may carry a heavy motor far out)."""
    unknown = sorted(set(tree) - set(LINK_KEYS))
    if unknown:
        raise ParamsError(f"{path}.{unknown[0]}: unknown key (a link has {', '.join(LINK_KEYS)})")
    length = _number(tree, "length_m", f"{path}.length_m")
    mass = _number(tree, "mass_kg", f"{path}.mass_kg")
    inertia = _number(tree, "inertia_kgm2", f"{path}.inertia_kgm2")
    com = None
    if "com_m" in tree:
        com = checks.number(f"{path}.com_m", tree["com_m"], ge=0, le=length, error=ParamsError)
    gyration = (inertia / mass) ** 0.5
    if gyration > length:
        warnings.warn(f"{path}.inertia_kgm2: radius of gyration {gyration:.3g} m is beyond the "
                      f"link's length {length:.3g} m (implausible for a slender link)",
                      stacklevel=3)
    return Link(length, mass, inertia, com)


def _mapping(tree: Mapping[str, Any], key: str, path: str) -> Mapping[str, Any]:
    if key not in tree:
        raise ParamsError(f"{path}: missing key")
    value = tree[key]
    if not isinstance(value, Mapping):
        raise ParamsError(f"{path}: must be a mapping, got {type(value).__name__}")
    return value


def params_from_dict(tree: Mapping[str, Any]) -> RobotParams:
    """Validate a parameter tree (the YAML layout) and build :class:`RobotParams`."""
    if not isinstance(tree, Mapping):
        raise ParamsError(f"<root>: must be a mapping, got {type(tree).__name__}")
    links_tree = _mapping(tree, "links", "links")
    links = {}
    for kind in LINK_KINDS:
        lt = _mapping(links_tree, kind, f"links.{kind}")
        links[kind] = _link(lt, f"links.{kind}")
    actuators = _mapping(tree, "actuators", "actuators")
    _known(actuators, "actuators", ("r_over_kt2", "rotor_inertia_kgm2"))
    act = _mapping(actuators, "r_over_kt2", "actuators.r_over_kt2")
    r_over_kt2 = tuple(_number(act, j, f"actuators.r_over_kt2.{j}") for j in ACTUATED_JOINTS)
    rotor = _rotor_inertia(actuators.get("rotor_inertia_kgm2", {}))
    limits = _mapping(tree, "limits", "limits")
    _known(limits, "limits", ("effort_nm", "velocity_radps", "knee_rad"))
    knee = _knee_limits(limits.get("knee_rad", list(KNEE_LIMITS_RAD)))
    unknown = set(tree) - {"gravity_mps2", "links", "actuators", "limits", "default_gait"}
    if unknown:
        raise ParamsError(f"{sorted(unknown)[0]}: unknown key")
    gait = _default_gait(tree.get("default_gait", {}))
    return RobotParams(
        gravity_mps2=_number(tree, "gravity_mps2", "gravity_mps2"),
        shank=links["shank"],
        thigh=links["thigh"],
        torso=links["torso"],
        r_over_kt2=r_over_kt2,  # type: ignore[arg-type]
        effort_limit_nm=_number(limits, "effort_nm", "limits.effort_nm"),
        velocity_limit_radps=_number(limits, "velocity_radps", "limits.velocity_radps"),
        rotor_inertia_kgm2=rotor,
        knee_limits_rad=knee,
        default_gait=gait,
    )


#: The motors a rotor inertia is given for (both legs alike).
ROTOR_KEYS = ("hip", "knee")


def _known(tree: Mapping[str, Any], path: str, keys) -> None:
    unknown = sorted(set(tree) - set(keys))
    if unknown:
        raise ParamsError(f"{path}.{unknown[0]}: unknown key ({path} has {', '.join(keys)})")


def _rotor_inertia(tree) -> tuple[float, float]:
    """``actuators.rotor_inertia_kgm2``: {hip, knee} (kg m^2, >= 0; a missing one is 0)."""
    path = "actuators.rotor_inertia_kgm2"
    if not isinstance(tree, Mapping):
        raise ParamsError(f"{path}: must be a mapping, got {type(tree).__name__}")
    _known(tree, path, ROTOR_KEYS)
    return tuple(checks.number(f"{path}.{k}", tree.get(k, 0.0), ge=0, error=ParamsError)
                 for k in ROTOR_KEYS)  # type: ignore[return-value]


def _knee_limits(value) -> tuple[float, float]:
    """``limits.knee_rad``: [lower, upper] of the physical knee (rad, flexion positive), within
    [0, pi] (the model's knee bends forward only) and lower < upper."""
    lower, upper = checks.numbers("limits.knee_rad", value, length=2, ge=0, error=ParamsError)
    if upper > math.pi:
        raise ParamsError(f"limits.knee_rad: upper must be <= pi, got {upper:g}")
    if not lower < upper:
        raise ParamsError(f"limits.knee_rad: lower {lower:g} must be < upper {upper:g}")
    return (lower, upper)


#: What a robot file's ``default_gait`` may give (GaitSpec's fields, SI units in the names).
DEFAULT_GAIT_KEYS = ("stride_m", "period_s", "impulse_weight", "swing_height_m",
                     "touchdown_speed_mps", "pulse_duration_s")


def _default_gait(tree) -> tuple:
    if not isinstance(tree, Mapping):
        raise ParamsError(f"default_gait: must be a mapping, got {type(tree).__name__}")
    unknown = sorted(set(tree) - set(DEFAULT_GAIT_KEYS))
    if unknown:
        raise ParamsError(f"default_gait.{unknown[0]}: unknown key (a default gait has "
                          f"{', '.join(DEFAULT_GAIT_KEYS)})")
    out = []
    for key in DEFAULT_GAIT_KEYS:
        if key in tree:
            bound = {"ge": 0} if key in ("impulse_weight", "touchdown_speed_mps") else {"gt": 0}
            out.append((key, checks.number(f"default_gait.{key}", tree[key], error=ParamsError,
                                           **bound)))
    return tuple(out)


def default_params_path() -> Path:
    """The shipped parameter file of the paper's robot (Table 1)."""
    return Path(str(resources.files("biped_planner.model") / "data" / "robots" / "table1.yaml"))


def shipped_robot_path(name: str) -> Path:
    """The robot file shipped under ``name`` (``data/robots/<name>.yaml``)."""
    return default_params_path().with_name(f"{name}.yaml")


#: The robot when none is named.
DEFAULT_ROBOT = "table1"


def shipped_robots() -> list[str]:
    """The names of the shipped robot files (``biped_planner/model/data/robots``)."""
    return sorted(p.stem for p in default_params_path().parent.glob("*.yaml"))


def robot_path(robot: str | Path | None) -> Path:
    """The file of ``robot``: a shipped name (``rabbit``), a robot YAML or URDF path, or None /
    "" for :data:`DEFAULT_ROBOT`. Raises ParamsError (``robot: ...``) for anything else."""
    text = str(robot).strip() if robot is not None else ""
    if not text:
        return shipped_robot_path(DEFAULT_ROBOT)
    if text in shipped_robots():
        return shipped_robot_path(text)
    path = Path(text)
    if path.suffix.lower() in (".yaml", ".yml", ".urdf") or path.exists():
        if not path.is_file():
            raise ParamsError(f"robot: no such file {text}")
        return path
    raise ParamsError(f"robot: {text!r} is neither a shipped robot ({', '.join(shipped_robots())})"
                      f" nor a .yaml or .urdf file")


def load_robot(robot: str | Path | None = None) -> RobotParams:
    """The robot named by ``robot`` (see :func:`robot_path`), loaded and validated."""
    return load_params(robot_path(robot))


def load_params(path: str | Path | None = None) -> RobotParams:
    """Load and validate a robot file (default: Table 1 of the paper): a robot YAML, a
    ``.urdf`` (:func:`robot_from_urdf`) or a robot YAML that names a URDF (``urdf:``)."""
    loaded = _load(Path(path) if path is not None else default_params_path())
    return loaded.params if isinstance(loaded, UrdfRobot) else loaded


@dataclasses.dataclass(frozen=True)
class UrdfRobot:
    """A robot read from a URDF: its parameters, the URDF's names and signs of the physical
    joints (for ``/joint_states`` and JointCommand) and the URDF text verbatim (for
    ``/robot_description``)."""

    params: RobotParams
    joints: UrdfJoints
    urdf_text: str


def robot_from_urdf(text: str, source: str = "<urdf>",
                    extra: Mapping[str, Any] | None = None) -> RobotParams:
    """The robot of a URDF text (``source`` names it in errors); ``extra``, in the robot
    file's layout without ``links``, gives what URDF does not carry (gravity_mps2,
    actuators.r_over_kt2, limits, default_gait; see :mod:`biped_planner.model.urdf_read`
    for the conventions and the refusals)."""
    return _urdf_robot(text, source, extra).params


def load_urdf_robot(robot: str | Path | None = None) -> UrdfRobot | None:
    """The robot named by ``robot`` (see :func:`robot_path`) if it comes from a URDF (a
    ``.urdf`` or a robot YAML with ``urdf:``), else None."""
    loaded = _load(robot_path(robot))
    return loaded if isinstance(loaded, UrdfRobot) else None


def _urdf_robot(text: str, source: str, extra: Mapping[str, Any] | None) -> UrdfRobot:
    from .urdf_read import read_urdf  # pinocchio and the URDF reader only for a URDF

    reading = read_urdf(text, source, extra, error=ParamsError)
    return UrdfRobot(params_from_dict(reading.tree), reading.joints, text)


def _read_text(path: Path, key: str = "<file>") -> str:
    try:
        return path.read_text()
    except OSError as exc:
        raise ParamsError(f"{key}: cannot read {path}: {exc.strerror}") from None


def _load(path: Path) -> RobotParams | UrdfRobot:
    """A robot file: a URDF, a YAML naming a URDF (``urdf:``, a path relative to the YAML;
    the YAML's other keys add what URDF lacks) or a robot YAML."""
    text = _read_text(path)
    if path.suffix.lower() == ".urdf":
        return _urdf_robot(text, str(path), None)
    try:
        tree = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ParamsError(f"<file>: {path} is not valid YAML: {exc}") from None
    if isinstance(tree, Mapping) and "urdf" in tree:
        name = tree["urdf"]
        if not isinstance(name, str) or Path(name).suffix.lower() != ".urdf":
            raise ParamsError(f"urdf: must be the path of a .urdf file, got {name!r}")
        urdf_path = path.parent / name
        if not urdf_path.is_file():
            raise ParamsError(f"urdf: no such file {urdf_path}")
        extra = {k: v for k, v in tree.items() if k != "urdf"}
        return _urdf_robot(_read_text(urdf_path, "urdf"), str(urdf_path), extra)
    return params_from_dict(tree)
