# Table 1 at twice the size: every length x2, mass x8, inertia x32, effort limit x16, joint
# speed limit x1/sqrt(2) (the same robot in units scaled by 2 in length, 8 in mass and sqrt(2)
# in time). With stride x2, period x sqrt(2), swing height x2, touchdown speed x sqrt(2) and
# W x 1/sqrt(2), its optimum is Table 1's scaled: J x 256 sqrt(2), the same joint angles over
# normalised time (test/test_any_robot.py).

gravity_mps2: 9.81

links:
  shank:
    length_m: 0.40
    mass_kg: 12.0
    inertia_kgm2: 0.16
  thigh:
    length_m: 0.40
    mass_kg: 16.0
    inertia_kgm2: 0.224
  torso:
    length_m: 0.60
    mass_kg: 40.0
    inertia_kgm2: 0.32

actuators:
  r_over_kt2:
    stance_knee: 1.0
    stance_hip: 1.0
    swing_hip: 1.0
    swing_knee: 1.0

limits:
  effort_nm: 640.0
  velocity_radps: 14.14213562373095

# Table 1's default gait at twice the size: stride x2, period x sqrt(2), W x 1/sqrt(2), swing
# height x2, touchdown speed x sqrt(2)
default_gait:
  stride_m: 0.4
  period_s: 0.848528137423857
  impulse_weight: 7.071067811865475
  swing_height_m: 0.08
  touchdown_speed_mps: 0.07071067811865477
