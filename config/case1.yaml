# Table III, desired impedance case (1).
impedance_controller:
  ros__parameters:
    gains:
      Lambda_d: [100.0, 100.0, 100.0, 300.0, 300.0, 300.0]
      D_d: [300.0, 300.0, 300.0, 300.0, 300.0, 300.0]
      K_d: [100.0, 100.0, 100.0, 500.0, 500.0, 500.0]
