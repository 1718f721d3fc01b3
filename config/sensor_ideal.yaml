# The ideal sensors of the paper ("no error on the force measurement") and exact encoders:
# every sensor.* error at 0 (the defaults), written out so that this layer undoes another.
free_floating_sim:
  ros__parameters:
    sensor:
      force_noise_std: 0.0
      torque_noise_std: 0.0
      wrench_bias: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      force_drift_std: 0.0
      torque_drift_std: 0.0
      bandwidth: 0.0
      delay_periods: 0
      force_resolution: 0.0
      torque_resolution: 0.0
      force_range: 0.0
      torque_range: 0.0
      joint_position_noise_std: 0.0
      joint_position_resolution: 0.0
      joint_velocity_noise_std: 0.0
      joint_velocity_resolution: 0.0

impedance_controller:
  ros__parameters:
    wrist_sensor:
      bandwidth: 0.0
      delay_periods: 0
    wrench_correction_bandwidth: 1000000000.0   # the reading at full rate: exact with this sensor
