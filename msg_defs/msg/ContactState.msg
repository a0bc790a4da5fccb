# Contact state of the simulated robot.

std_msgs/Header header
string stance_leg                 # "left" or "right"
bool left_in_contact
bool right_in_contact
uint32 step_index
float64[] ground_force            # force of the ground on the stance foot [x, z] (N)
float64 stance_foot_x_m           # world position of the stance foot along x (m)
bool fallen
string fall_reason
