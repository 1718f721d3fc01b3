# The law as printed: no null-space damping, the wrist reading fed back as it is.
impedance_controller:
  ros__parameters:
    force_feedback: false         # Figs. 4-7 were made without force measurement
    nullspace_damping: 0.0
    wrench_prediction: false
    force_feedback_gain: 1.0
