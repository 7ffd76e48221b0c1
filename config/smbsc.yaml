# Sliding-mode back-stepping controller (continuum paper Eqs. 5-21). Gains are not printed
# in the paper; these are ours (docs/continuum.md).
/**/smbsc_controller:
  ros__parameters:
    plant: continuum
    k1: 20.0
    k2: 20.0
    d_bar: 1.5          # >= ||d|| = 0.5*sqrt(8) = 1.414 of case 2
    gamma_exponent: 2.0
    switching: continuous
