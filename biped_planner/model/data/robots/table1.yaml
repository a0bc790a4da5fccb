# Physical parameters of the five-link biped: Table 1 of Tsujita, Tsuchiya & Kawano (1999),
# "A study on optimal motion of a biped locomotion machine".
# Override any key with your own file: biped_planner.model.params.load_params(path).
# Units are SI and in the key names. Assumptions (docs/model.md): each link's centre of mass
# at mid-length (a link may say otherwise with com_m: the CoM's distance along the link from
# its joint nearer the hip, i.e. the knee for the shank, the hip for thigh and torso); the torso
# pivots at the hip; both hips share that point; point feet.

gravity_mps2: 9.81

links:
  shank:              # paper's links 1 (stance) and 5 (swing)
    length_m: 0.20
    mass_kg: 1.5
    inertia_kgm2: 5.0e-3   # about the link's centre of mass, sagittal axis (y)
  thigh:              # paper's links 2 (stance) and 4 (swing)
    length_m: 0.20
    mass_kg: 2.0
    inertia_kgm2: 7.0e-3
  torso:              # paper's link 3, the main body
    length_m: 0.30
    mass_kg: 5.0
    inertia_kgm2: 1.0e-2

# DC motors: the coil-loss weight R_i / K_Ti^2 of Eq. 38 for each actuated chain joint
# (i = 2..5 in the paper; ohm / (N m / A)^2). The paper gives no motor data, so every joint
# has weight 1: J_L is then the integral of the squared joint torques (N^2 m^2 s).
actuators:
  r_over_kt2:
    stance_knee: 1.0
    stance_hip: 1.0
    swing_hip: 1.0
    swing_knee: 1.0

# Limits of the actuated joints (knee, hip of either leg): used by the planner's constraints,
# by the plant's torque saturation and written into the URDFs.
limits:
  effort_nm: 40.0
  velocity_radps: 20.0
