scenario: train_passenger
description: "Passenger coach (Table 3) at 50 m/s on FRA class 5 track; no controller, the plant free-runs (wait_for_command false) and publishes the car-body floor IMUs at 500 Hz."
namespace: /train
plant:
  kind: train
  params_file: train.yaml
  params:
    vehicle: passenger
    speed: 50.0
    track_class: 5
    wait_for_command: false
time: {mode: lockstep, dt: 0.002, duration: 20.0}
record: {topics: [/train/joint_states, /train/imu_front, /train/imu_centre, /train/imu_rear]}
