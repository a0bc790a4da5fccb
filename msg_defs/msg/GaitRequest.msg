# A request to the upper-level planner for one periodic walking step
# (Tsujita, Tsuchiya & Kawano 1999). Every field has the documented default, so a
# partial `ros2 topic pub` of this message means the defaults, not zeros.

std_msgs/Header header
string request_id

float64 stride_m 0.2              # one step, foothold to foothold (m)
float64 period_s 0.6              # one step (s), the paper's t_f
float64 impulse_weight 10.0       # the paper's W in J_H = W * sum(du_i^2) (1/s)
bool use_impulse true             # false drops the odd sin((2n-1)pi t/t_f) terms (paper's Fig. 4)
int32 modes 2                     # N Fourier modes (2 -> 14 coefficients)
float64 swing_height_m 0.04       # apex of the swing-foot path above the ground (m)
float64 touchdown_speed_mps 0.05  # downward swing-foot speed at heel strike (m/s), > 0 = transversal
string method "fourier-sqp"       # fourier-sqp | fourier-ipopt | collocation
string torso "exact"              # exact | linear (the paper's Eq. 27)
