# Table 1 with the torso's mass x3 (15 kg; its inertia unchanged): a robot whose torso
# dominates, for the planner's and controller's bounds that must scale with the robot.

gravity_mps2: 9.81

links:
  shank:
    length_m: 0.20
    mass_kg: 1.5
    inertia_kgm2: 5.0e-3
  thigh:
    length_m: 0.20
    mass_kg: 2.0
    inertia_kgm2: 7.0e-3
  torso:
    length_m: 0.30
    mass_kg: 15.0
    inertia_kgm2: 1.0e-2

actuators:
  r_over_kt2:
    stance_knee: 1.0
    stance_hip: 1.0
    swing_hip: 1.0
    swing_knee: 1.0

limits:
  effort_nm: 40.0
  velocity_radps: 20.0
