# The planner's answer to a GaitRequest. On success it carries everything needed to
# evaluate the planned step exactly at any time t in [0, period_s]:
#   waist (hip) position relative to the stance foot (m, x forward, z up), Eqs. 21-23:
#     x_b(t) = S t / t_f + alpha[0] + sum_n alpha[3n-2] sin((2n-1)pi t/t_f)
#              + alpha[3n-1] cos(2n pi t/t_f) + alpha[3n] sin(2n pi t/t_f)
#     z_b(t) = beta[0]  + (same basis with beta)
#   swing-foot path: see swing_params and docs/model.md
#   torso pitch (absolute, rad, about +y): Chebyshev series torso_coeffs on [0, t_f]
#   legs: inverse kinematics, knee forward.

std_msgs/Header header
string request_id
bool success
string message                    # why it failed, or "superseded", or a short summary
string robot_id                   # RobotParams.robot_id of the robot the plan was made for (the
                                  # planner's robot: a hash of its nominal numbers); the plant
                                  # and the controller ignore a plan whose robot_id is not
                                  # theirs, with one warning. Empty: not known (a message made
                                  # without it, or read from a bag recorded before GaitPlan had
                                  # it): taken as for their robot, with one info line.

# The request, echoed (every field explicit: the planner's defaults filled in)
float64 stride_m
float64 period_s
float64 impulse_weight
bool use_impulse
int32 modes
float64 swing_height_m
float64 touchdown_speed_mps
string method
string torso
string impulse_model              # ideal | pulse
float64 pulse_duration_s          # pulse: the switch impulses' duration (s)
float64 max_zero_dynamics_eigenvalue  # the request's bound on (sigma+/sigma-)^2 (0: none)

# Fourier coefficients of the waist trajectory (alpha: x, beta: z), length 3N+1
float64[] alpha
float64[] beta

# Swing-foot path z_c(t, S, t_f) parameters, named in swing_param_names
string[] swing_param_names
float64[] swing_params

# Torso BVP solution and its node scheme
string torso_scheme               # e.g. "chebyshev-rectangular"
int32 torso_nodes                 # number of collocation nodes of the ankle equation
float64[] torso_coeffs            # Chebyshev coefficients of the absolute torso pitch (rad) on [0, period_s]

# Costs (Eqs. 37-39) and solver statistics
float64 cost                      # J = J_L + J_H
float64 cost_continuous           # J_L (N^2 m^2 s with R/K_T^2 = 1)
float64 cost_impulse              # J_H
float64 solve_time_s
float64 build_time_s
int32 iterations
float64 constraint_violation
float64 max_abs_ankle_torque      # residual passive-ankle torque of the plan (N m)
float64 min_normal_force_n
float64 com_height_range_m

# Dense sampling of the five chain joints (stance_ankle, stance_knee, stance_hip,
# swing_hip, swing_knee): positions, velocities, accelerations, feed-forward efforts.
trajectory_msgs/JointTrajectory trajectory

float64[] impulse_torques         # joint impulses at the switch, actuated joints (N m s)
float64[] ground_impulse          # impulse of the ground on the new stance foot [x, z] (N s)
