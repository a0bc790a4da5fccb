"""The robot as MuJoCo's MJCF, generated from the robot description (any robot: a shipped one,
a robot YAML, a URDF's numbers) and the plant's contact settings. Pure text: no mujoco import
(``biped model --mjcf FILE`` writes it for MuJoCo's own viewer).

The tree (conventions of ``docs/model.md``: x forward, z up, every hinge about +y, a positive
rotation tilting +z towards +x):

* ``torso``: a planar floating base at the hip, ``root_x`` (slide x), ``root_z`` (slide z),
  ``root_pitch`` (hinge y: the torso's absolute pitch phi3); its CoM ``com_m`` above the hip.
* per leg (``left``, ``right``): ``*_thigh`` on the hinge ``*_hip`` (thigh pitch relative to
  the torso from hanging straight down), ``*_shank`` on ``*_knee`` (shank relative to thigh,
  positive = knee forward), with the point foot at the shank's end: the joints of
  :data:`~biped_planner.model.joints.PHYSICAL_JOINTS` with the same names and signs (the
  passive ankle of a point foot is no joint here).
* ``armature`` of a hip/knee is the robot's reflected rotor inertia; no joint damping, no
  joint limits (the exact plant has neither); motors ``*_hip``/``*_knee`` with the effort limit
  as ``ctrlrange``.
* masses and inertias: ``<inertial>`` of each body (the geoms are massless); the planar
  inertia is the link's; MuJoCo's other two axes get the same value (they never move).
  The mismatch factors of the chain links 1-5 go to the physical links as they stand at the
  start (left leg stance): left shank, left thigh, torso, right thigh, right shank.

Contacts: only with the floor. The floor has ``contype=1 conaffinity=0``, every robot geom
``contype=0 conaffinity=1``, so robot geoms never collide with one another (both legs are in
the plane y = 0). Colliding with the floor: the feet (spheres of ``mujoco_foot_radius_m``,
centred on the foot point), the knees (the same spheres) and the torso (a capsule from hip to
head); a knee or torso contact is a fall. The floor plane lies one foot radius below z = 0,
so a foot point resting on it is at z = 0 as in the exact model. Sites mark the named points
(``hip``, ``head``, ``*_knee``, ``*_foot``) and the torso's CoM (the IMU).
"""
from __future__ import annotations

from xml.sax.saxutils import quoteattr

from biped_planner.model.params import RobotParams

from .config import PlantConfig

__all__ = ["mjcf_xml", "LEG_LINKS", "FLOOR", "FOOT_GEOMS", "KNEE_GEOMS", "TORSO_GEOM",
           "JOINTS", "SITES"]

#: The MJCF's hinge joints of the legs (qpos 3..6, after root_x, root_z, root_pitch).
JOINTS = ("left_hip", "left_knee", "right_hip", "right_knee")
#: The chain link (0-based, paper's 1..5 minus 1) whose numbers each physical link takes.
LEG_LINKS = {"left": (1, 0), "right": (3, 4)}             # leg -> (thigh, shank)
FLOOR = "floor"
FOOT_GEOMS = {"left": "left_foot", "right": "right_foot"}
KNEE_GEOMS = {"left": "left_knee", "right": "right_knee"}
TORSO_GEOM = "torso"
SITES = ("hip", "head", "torso_com", "left_knee", "left_foot", "right_knee", "right_foot")


def _f(x: float) -> str:
    return repr(float(x))


def _v(*xs) -> str:
    return " ".join(_f(x) for x in xs)


def mjcf_xml(params: RobotParams, config: PlantConfig | None = None,
             model_name: str = "biped") -> str:
    """The MJCF text of ``params`` (mismatch factors applied as the module docstring says)
    with the contact settings of ``config`` (default: :class:`PlantConfig`'s)."""
    cfg = config if config is not None else PlantConfig()
    links = params.chain_links()
    torso = links[2]
    r = cfg.mujoco_foot_radius_m
    lim = params.effort_limit_nm
    rotor_hip, rotor_knee = params.rotor_inertia_kgm2
    solref = _v(*cfg.mujoco_solref)
    solimp = _v(*cfg.mujoco_solimp)
    friction = _v(cfg.mu, 0.0, 0.0)
    hip_z = params.leg_length_m

    def inertial(com_z: float, link) -> str:
        i = link.inertia_kgm2
        return (f'<inertial pos="0 0 {_f(com_z)}" mass="{_f(link.mass_kg)}" '
                f'diaginertia="{_v(i, i, i)}"/>')

    def leg(side: str) -> str:
        thigh, shank = (links[k] for k in LEG_LINKS[side])
        L_t, L_s = thigh.length_m, shank.length_m
        return f"""
      <body name="{side}_thigh">
        <joint name="{side}_hip" type="hinge" axis="0 1 0" armature="{_f(rotor_hip)}"/>
        {inertial(-thigh.com_from_hip_side_m, thigh)}
        <geom name="{side}_thigh" class="visual" type="capsule" fromto="0 0 0 0 0 {_f(-L_t)}"/>
        <body name="{side}_shank" pos="0 0 {_f(-L_t)}">
          <joint name="{side}_knee" type="hinge" axis="0 1 0" armature="{_f(rotor_knee)}"/>
          {inertial(-shank.com_from_hip_side_m, shank)}
          <geom name="{side}_shank" class="visual" type="capsule" fromto="0 0 0 0 0 {_f(-L_s)}"/>
          <geom name="{side}_knee" class="floor_contact" type="sphere" size="{_f(r)}"/>
          <geom name="{side}_foot" class="floor_contact" type="sphere" size="{_f(r)}"
                pos="0 0 {_f(-L_s)}"/>
          <site name="{side}_knee" pos="0 0 0"/>
          <site name="{side}_foot" pos="0 0 {_f(-L_s)}"/>
        </body>
      </body>"""

    motors = "\n".join(
        f'    <motor name="{j}" joint="{j}" gear="1" ctrlrange="{_v(-lim, lim)}"/>'
        for j in JOINTS)
    visual_r = 0.02 * params.leg_length_m
    return f"""<mujoco model={quoteattr(model_name)}>
  <!-- generated by biped_locomotion (biped_controller/sim/mjcf.py) from robot {params.robot_id}:
       planar five-link biped, point feet; contacts only with the floor -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{_f(cfg.mujoco_timestep_s)}" gravity="0 0 {_f(-params.gravity_mps2)}"
          cone="{cfg.mujoco_cone}" impratio="{_f(cfg.mujoco_impratio)}" integrator="Euler">
    <flag energy="enable"/>
  </option>
  <default>
    <joint damping="0" frictionloss="0"/>
    <geom contype="0" conaffinity="0" solref="{solref}" solimp="{solimp}"
          friction="{friction}" condim="3"/>
    <default class="visual">
      <geom size="{_f(visual_r)}" group="1" rgba="0.6 0.6 0.7 1"/>
    </default>
    <default class="floor_contact">
      <geom contype="0" conaffinity="1" group="2" rgba="0.9 0.3 0.2 1"/>
    </default>
    <site size="{_f(2 * visual_r)}" group="3"/>
  </default>
  <worldbody>
    <light pos="0 -2 3" dir="0 1 -1.5"/>
    <geom name="{FLOOR}" type="plane" size="0 0 1" pos="0 0 {_f(-r)}" contype="1"
          conaffinity="0" rgba="0.8 0.8 0.8 1"/>
    <body name="torso" pos="0 0 {_f(hip_z)}">
      <joint name="root_x" type="slide" axis="1 0 0"/>
      <joint name="root_z" type="slide" axis="0 0 1"/>
      <joint name="root_pitch" type="hinge" axis="0 1 0"/>
      {inertial(torso.com_from_hip_side_m, torso)}
      <geom name="{TORSO_GEOM}" class="floor_contact" type="capsule" size="{_f(r)}"
            fromto="0 0 0 0 0 {_f(torso.length_m)}"/>
      <geom name="torso_visual" class="visual" type="capsule"
            fromto="0 0 0 0 0 {_f(torso.length_m)}"/>
      <site name="hip" pos="0 0 0"/>
      <site name="head" pos="0 0 {_f(torso.length_m)}"/>
      <site name="torso_com" pos="0 0 {_f(torso.com_from_hip_side_m)}"/>{leg("left")}{leg("right")}
    </body>
  </worldbody>
  <actuator>
{motors}
  </actuator>
</mujoco>
"""
