# orbiter6, an example of "Your own arm" (docs/own_arm.md): layer it after the scenario's
# files, e.g. run_scenarios --scenarios recommended/case1 --params-file THIS_FILE.
# It sets what belongs to the arm: its URDF, its tool frame, the contact configuration (one
# angle per joint, in URDF order) and the planner's effort budget. The target, the gains
# and the sensor stay the scenario's.
/**:
  ros__parameters:
    urdf_path: robots/orbiter6/orbiter6.urdf   # a package config file, or a path of yours
    ee_frame: tool0                            # the wrist sensor's and the task's frame
    grasp:
      joint_positions: [0.1, 0.5, 1.3, 0.2, -0.9, 0.1]
