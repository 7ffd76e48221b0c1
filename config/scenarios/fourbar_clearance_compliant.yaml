scenario: fourbar_clearance_compliant
description: "Clearance joint plus a compliant crank-coupler joint K = 4.05 N m/rad (Figs. 5-6, Table 4 row 2). No controller: the plant free-runs (wait_for_command false)."
namespace: /fourbar
plant:
  kind: fourbar
  params_file: fourbar.yaml
  params:
    configuration: clearance_compliant
    wait_for_command: false
time: {mode: lockstep, dt: 0.001, duration: 5.16}
record: {topics: []}
