# A request to the upper-level planner for one periodic walking step
# (Tsujita, Tsuchiya & Kawano 1999). A partial `ros2 topic pub` of this message means the
# defaults, not zeros:
# - The robot-dependent fields (stride_m, period_s, impulse_weight, swing_height_m,
#   touchdown_speed_mps, pulse_duration_s: those a robot file's default_gait may give, and the
#   pulse's duration, carried to a robot like a time) default on the wire to a
#   sentinel meaning "the planner's current default for its robot". That default is the
#   planner node's start-up gait: its parameter of the same name, which defaults to
#   GaitSpec.for_robot(its robot), the robot file's default gait where it gives one.
#   The sentinel is 0.0 where a value must be > 0 (stride_m, period_s, swing_height_m,
#   pulse_duration_s) and
#   -1.0 where 0 means something (impulse_weight 0: no impulse cost; touchdown_speed_mps 0: a
#   tangential touch-down). Only exactly the sentinel means "default": any other value is
#   taken as given and checked (a stride of -0.5 is refused naming stride_m).
# - The other fields default to GaitSpec's values (the same for every robot).

std_msgs/Header header
string request_id

float64 stride_m 0.0              # one step, foothold to foothold (m); 0.0 = the planner's default
float64 period_s 0.0              # one step (s), the paper's t_f; 0.0 = the planner's default
float64 impulse_weight -1.0       # the paper's W in J_H = W * sum(du_i^2) (1/s); -1.0 = the planner's default
bool use_impulse true             # false drops the odd sin((2n-1)pi t/t_f) terms (paper's Fig. 4)
int32 modes 2                     # N Fourier modes (2 -> 14 coefficients)
float64 swing_height_m 0.0        # apex of the swing-foot path above the ground (m); 0.0 = the planner's default
float64 touchdown_speed_mps -1.0  # downward swing-foot speed at heel strike (m/s), > 0 = transversal, 0 = tangential; -1.0 = the planner's default
string method "fourier-sqp"       # fourier-sqp | fourier-ipopt | collocation
string torso "exact"              # exact | linear (the paper's Eq. 27)
string impulse_model "ideal"      # ideal: the switch impulses act in zero time (the paper); pulse: torque pulses du/pulse_duration_s at the step's start, within the effort limit at every instant
float64 pulse_duration_s 0.0      # pulse: the impulses' duration (s); 0.0 = the planner's default (8 ms for Table 1)
float64 max_zero_dynamics_eigenvalue 0.0  # bound on (sigma+/sigma-)^2, the step-map eigenvalue of the zero dynamics (sigma: angular momentum about the stance foot after/before the strike); smaller forgets disturbances faster; 0.0 = no bound
