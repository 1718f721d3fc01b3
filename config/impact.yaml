# Fig. 7: the target tumbles 0.05 rad/s faster than the planner assumed, so the
# end-effector starts 0.05 rad/s off its desired twist. Layer on case1.yaml.
free_floating_sim:
  ros__parameters:
    grasp:
      tumble_rate_error: 0.05
