# The paper's claim, measured: the controller needs no target parameters. Target mass
# (inertia scaled with it, Table I's shape) x grasp offset (the target's centre of mass
# along the end-effector z axis) x control law, around recommended/case1 with the realistic
# wrist sensor. Both laws plan with the same estimate (Table II, 50 kg); only the plant's
# target changes. 5 x 3 x 2 = 30 points.
#
#   sweep config/sweeps/target_uncertainty.yaml      (about 15 min on 2 cores)
sweep:
  name: target_uncertainty
  base:
    family: recommended
    case: case1
    sensor: realistic
  duration: 30.0        # s after contact: the 20 s plan and the verdict's 10 s window
  seed: 1
  grid:
    mode: cross
    factors:
      target.mass: {geomspace: [10.0, 2000.0, 5], scale_with: [target.inertia]}
      target.grasp_offset[2]: [0.25, 0.75, 1.5]
      family: [recommended, paper]
