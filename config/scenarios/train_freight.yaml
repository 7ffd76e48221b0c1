scenario: train_freight
description: "Loaded freight wagon with 18-100 bogies (Table 4) at 20 m/s on FRA class 5 track; friction wedges; free-running plant, floor IMUs at 500 Hz."
namespace: /train
plant:
  kind: train
  params_file: train.yaml
  params:
    vehicle: freight
    speed: 20.0
    track_class: 5
    wait_for_command: false
time: {mode: lockstep, dt: 0.002, duration: 20.0}
record: {topics: [/train/joint_states, /train/imu_front, /train/imu_centre, /train/imu_rear]}
