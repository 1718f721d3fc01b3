# Remedies on (docs/design.md, "Remedies"): null-space damping of the self-motion, and the causal-sensor
# remedy (the wrench under the new torque predicted from an online inertia estimate).
impedance_controller:
  ros__parameters:
    force_feedback: true          # eqs (21)-(23) with the wrist wrench
    nullspace_damping: 1.0
    wrench_prediction: true
    force_feedback_gain: 1.0
