# RABBIT, as in OptimTraj's five-link biped demo (M. Kelly), after Westervelt, Grizzle &
# Koditschek (2003), "Hybrid zero dynamics of planar biped walkers". Tibia 3.2 kg, femur 6.8 kg,
# torso 20 kg. CoM positions in this project's convention (from the joint nearer the hip):
# OptimTraj measures the torso's 0.2 m from its top (Derive_Equations.m), i.e. 0.425 m from
# the hip on the 0.625 m torso. Its default gait: 0.4 m steps in 0.8 s (MAIN.m,
# stepConstraint.m). OptimTraj gives no joint speed limit and no motor data: 20 rad/s and
# R/K_T^2 = 1 as for Table 1.

gravity_mps2: 9.81

links:
  shank:
    length_m: 0.4
    mass_kg: 3.2
    inertia_kgm2: 0.93
    com_m: 0.128           # from the knee
  thigh:
    length_m: 0.4
    mass_kg: 6.8
    inertia_kgm2: 1.08
    com_m: 0.163           # from the hip
  torso:
    length_m: 0.625
    mass_kg: 20.0
    inertia_kgm2: 2.22
    com_m: 0.425           # from the hip

actuators:
  r_over_kt2:
    stance_knee: 1.0
    stance_hip: 1.0
    swing_hip: 1.0
    swing_knee: 1.0

limits:
  effort_nm: 100.0
  velocity_radps: 20.0

# OptimTraj's gait (the rest: GaitSpec's defaults)
default_gait:
  stride_m: 0.4
  period_s: 0.8
