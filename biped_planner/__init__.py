"""The upper level and the robot (see ``docs/architecture.md``).

- :mod:`.model`     the robot: parameters, one CasADi model, joints, URDFs (shared by everyone)
- the planner:      :mod:`.gait` (the request), :mod:`.planner` (entry), :mod:`.fourier_nlp`
                    (the paper's transcription), :mod:`.collocation` (the cross-check),
                    :mod:`.plan` (a planned step, evaluated exactly), :mod:`.trajectory`
- :mod:`.ros`       the ROS glue both packages share (QoS, lifecycle, message conversions)
- :mod:`.nodes`     the planner's ROS node shells
- below everything: :mod:`.checks` (value checks), :mod:`.compiled` (CasADi -> C cache)
"""
