# A realistic wrist force/torque sensor and joint encoders (layer it after the case file).
# The values and their sources are in docs/results.md ("Sensor profiles"): a 6-axis wrist
# sensor of the ATI Mini45 / Gamma class (about ±290 N, ±10 N m) read at 1 kHz, and
# 17-bit absolute joint encoders.
free_floating_sim:
  ros__parameters:
    sensor:
      force_noise_std: 0.1          # N, per axis
      torque_noise_std: 0.005       # N m, per axis
      wrench_bias: [0.6, -0.8, 0.5, 0.03, -0.04, 0.02]   # N, N m: what a tare removes
      force_drift_std: 0.005        # N/sqrt(s): 0.04 N over a minute (temperature)
      torque_drift_std: 0.0002      # N m/sqrt(s)
      bandwidth: 200.0              # Hz, the sensor's low-pass filter
      delay_periods: 1              # one control period of transport
      force_resolution: 0.02        # N
      torque_resolution: 0.0005     # N m
      force_range: 290.0            # N
      torque_range: 10.0            # N m
      joint_position_noise_std: 0.0
      joint_position_resolution: 4.8e-05  # rad: 17 bits per turn
      joint_velocity_noise_std: 0.001     # rad/s, the drive's filtered rate estimate
      joint_velocity_resolution: 0.0
      # the base's navigation (docs/design.md, "Sensor model"): a star tracker's attitude,
      # a gyro's rate with its bias, relative navigation's position and velocity
      base_attitude_noise_std: 1.0e-4     # rad (about 20 arcsec)
      base_rate_noise_std: 1.0e-5         # rad/s
      base_rate_bias: [1.0e-5, -1.0e-5, 0.5e-5]   # rad/s
      base_position_noise_std: 1.0e-3     # m
      base_velocity_noise_std: 1.0e-3     # m/s
      seed: 1

impedance_controller:
  ros__parameters:
    wrist_sensor:                   # what the controller knows of its sensor (the datasheet)
      bandwidth: 200.0
      delay_periods: 1
    # the remedy compensates the estimated body's wrench without feeding the reading back:
    # a reading error delta acts on the impedance as Lambda_d G delta (README, "Sensor")
    wrench_correction_bandwidth: 0.0
