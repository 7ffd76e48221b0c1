# Feedback linearisation (continuum paper Eqs. 22-26), v = q_d'' + K_d e' + K_p e.
# Gains are not printed in the paper; critically damped, omega_n = 2 rad/s (docs/continuum.md).
/**/fl_controller:
  ros__parameters:
    plant: continuum
    kp: [4.0]
    kd: [4.0]
