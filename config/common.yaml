# Shared by every scenario. A run layers: common.yaml, a family (paper.yaml or
# recommended.yaml), a case (case1.yaml, case2.yaml; impact = case1.yaml + impact.yaml):
#   ros2 run space_robot_impedance free_floating_sim --ros-args \
#     --params-file common.yaml --params-file recommended.yaml --params-file case1.yaml
# Floats are written as 1.0: rclpy types a parameter by its default.
/**:
  ros__parameters:
    urdf_path: ""                 # '' = the package's config/chaser.urdf
    ee_frame: ee
    world_frame: world            # the inertial frame id, of both nodes' messages
    grasp:                        # the contact state (t = 0), docs/design.md
      base_position: [0.0, 0.0, 0.0]
      base_orientation: [0.0, 0.0, 0.0, 1.0]
      joint_positions: [0.2, 0.5, 0.3, 1.5, -0.3, -0.5, 0.1]
      tumble_rate: 0.05           # rad/s, what the planner expects
      tumble_axis: [0.0, 1.0, 0.0]
      contact_time: 0.2           # s of pre-contact phase: the controller tares the wrist sensor
    control_period: 0.001         # s, the simulator's states and the controller's filters

free_floating_sim:
  ros__parameters:
    mode: lockstep
    physics_dt: 0.001
    command_timeout: 0.5
    target:                       # true values, Table I (the controller never sees them)
      mass: 140.0
      inertia: [18.0, 20.0, 22.0]
      grasp_offset: [0.0, 0.0, 0.5]
      grasp_orientation: [0.0, 0.0, 0.0, 1.0]

impedance_controller:
  ros__parameters:
    use_sim_time: true            # its clock is the simulator's /clock (sync: latest's timer);
                                  # against a stack stamped on the wall clock, set false
    task_frame: base
    estimated_target:             # Table II, used by the planner (and as the estimator's prior)
      mass: 50.0
      inertia: [10.0, 10.0, 10.0]
      grasp_offset: [0.0, 0.0, 0.5]
      grasp_orientation: [0.0, 0.0, 0.0, 1.0]
    planner:
      duration: 20.0
