# The law as printed: no null-space damping, the wrist reading fed back as it is.
impedance_controller:
  ros__parameters:
    force_feedback: false         # Figs. 4-7 were made without force measurement
    nullspace_damping: 0.0
    wrench_prediction: false
    force_feedback_gain: 1.0
    # the printed law lets the arm's self-motion drift: its nominal prediction reaches joints 3
    # and 5's limits at about 16 s (README, "Planner feasibility"); reproduce it anyway
    planner:
      on_infeasible: warn
