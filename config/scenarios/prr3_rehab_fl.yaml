scenario: prr3_rehab_fl
description: "3PRR rehabilitation motion with the 20 N load, feedback linearisation on the reduced model S^T M S (omega_n = 100 rad/s, critically damped, about the bandwidth of the fuzzy law near e = 0)."
namespace: /prr3
plant:
  kind: prr3
  params_file: prr3.yaml
controller:
  kind: fl
  params: {kp: [10000.0], kd: [200.0]}
  model: {}
reference:
  kind: rehab
  params: {amplitude: 0.35, omega: 1.0, height: 0.35, z: 0.0}
time: {mode: lockstep, dt: 0.001, duration: 12.6}
