# Monte Carlo around recommended/case1 with the realistic wrist sensor: the target's mass
# (log-uniform over 10-2000 kg, inertia scaled with it) and its inertia's size again (x0.5-2,
# the shape kept, so the body stays physical), the direction of its centre of mass from the
# grasp (uniform on the sphere, 0.5 m away), the tumble's axis (uniform on the sphere) and
# rate (both nodes: the planner plans for it), and the wrist sensor's noise level
# (x0.3-3 of the profile's 0.1 N / 0.005 N m). Each sample has its own noise seed.
#
#   sweep config/sweeps/monte_carlo.yaml             (about 12 min on 2 cores)
#   sweep config/sweeps/monte_carlo.yaml --map target.mass grasp.tumble_rate
sweep:
  name: monte_carlo
  base:
    family: recommended
    case: case1
    sensor: realistic
  duration: 30.0
  seed: 2026
  monte_carlo:
    samples: 24
    factors:
      target.mass: {distribution: log_uniform, low: 10.0, high: 2000.0, scale_with: [target.inertia]}
      target.inertia: {distribution: log_uniform, low: 0.5, high: 2.0, scale: true}
      target.grasp_offset: {distribution: direction}
      grasp.tumble_axis: {distribution: direction}
      grasp.tumble_rate: {distribution: uniform, low: 0.01, high: 0.08}
      sensor.force_noise_std:
        distribution: log_uniform
        low: 0.3
        high: 3.0
        scale: true
        scale_with: [sensor.torque_noise_std]
