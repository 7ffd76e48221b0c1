scenario: prr3_rehab_smbsc
description: 3PRR rehabilitation motion with the 20 N load, SMBSC on the reduced model S^T M S (the controller's model knows the load; set model.load_force 0 to hide it).
namespace: /prr3
plant:
  kind: prr3
  params_file: prr3.yaml
controller:
  kind: smbsc
  params: {k1: 100.0, k2: 100.0, d_bar: 2.0, gamma_exponent: 2.0, switching: continuous}
  model: {}
reference:
  kind: rehab
  params: {amplitude: 0.35, omega: 1.0, height: 0.35, z: 0.0}
time: {mode: lockstep, dt: 0.001, duration: 12.6}
