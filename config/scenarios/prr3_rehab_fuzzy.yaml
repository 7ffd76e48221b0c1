scenario: prr3_rehab_fuzzy
description: 3PRR rehabilitation motion (roll 0.35 sin t, x = z = 0, height 0.35 m) with the 20 N patient load, Mamdani fuzzy control (prr3 paper, Section 5).
namespace: /prr3
plant:
  kind: prr3
  params_file: prr3.yaml
controller:
  kind: fuzzy
  params_file: fuzzy.yaml
reference:
  kind: rehab
  params: {amplitude: 0.35, omega: 1.0, height: 0.35, z: 0.0}
time: {mode: lockstep, dt: 0.001, duration: 12.6}
