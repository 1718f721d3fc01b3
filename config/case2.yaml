# Table IV, desired impedance case (2).
impedance_controller:
  ros__parameters:
    gains:
      Lambda_d: [1.0, 1.0, 1.0, 30.0, 30.0, 30.0]
      D_d: [0.05, 0.05, 0.05, 20.0, 20.0, 20.0]
      K_d: [1.0, 1.0, 1.0, 50.0, 50.0, 50.0]
