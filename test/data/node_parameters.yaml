# Every node's declared parameters and their types: a public interface (launch files and
# `ros2 param` use the names). test/test_node_parameters.py compares the nodes with this.
# Changing it is changing the interface: say so in the change's message.
controller:
  adjust: bool
  adjust_gain: double
  kd: double_array
  kp: double_array
  mode: string
  pd_kd: double_array
  pd_kp: double_array
  period_threshold_s: double
  robot: string
  start_type_description_service: bool
  state_timeout_s: double
  stride_threshold_m: double
  summary_json: string
  use_sim_time: bool
planner:
  impulse_weight: double
  markers_rate_hz: double
  method: string
  modes: integer
  nodes: integer
  period_s: double
  plan_at_startup: bool
  request_policy: string
  request_queue_depth: integer
  robot: string
  start_type_description_service: bool
  stride_m: double
  swing_height_m: double
  torso: string
  touchdown_speed_mps: double
  trajectory_rate_hz: double
  use_impulse: bool
  use_sim_time: bool
plant:
  control_period_s: double
  delay_periods: integer
  impulse_spread_s: double
  inertia_factors: double_array
  internal_step_s: double
  lockstep: bool
  lockstep_timeout_s: double
  mass_factors: double_array
  max_steps: integer
  mu: double
  noise_position_rad: double
  noise_seed: integer
  noise_velocity_radps: double
  push_impulse_ns: double
  push_time_s: double
  robot: string
  start_type_description_service: bool
  summary_json: string
  use_sim_time: bool
recorder:
  chunk_size: integer
  compression: string
  discovery_period_s: double
  exclude_regex: string
  flush_period_s: double
  include_hidden_topics: bool
  output: string
  queue_depth: integer
  regex: string
  start_type_description_service: bool
  topics: string_array
  use_sim_time: bool
replay:
  bag: string
  clock: bool
  delay_s: double
  loop: bool
  progress_period_s: double
  queue_depth: integer
  rate: double
  start_offset_s: double
  start_type_description_service: bool
  topics: string_array
  use_sim_time: bool
  wait_for_subscribers: integer
  wait_timeout_s: double
robot_description:
  robot: string
  start_type_description_service: bool
  urdf: string
  use_sim_time: bool
