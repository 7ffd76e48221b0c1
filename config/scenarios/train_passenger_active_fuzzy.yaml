scenario: train_passenger_active_fuzzy
description: "train_passenger with the four active secondary-suspension forces driven by the model-free fuzzy law on the car-body bounce and sway velocities (skyhook-like; lockstep)."
namespace: /train
plant:
  kind: train
  params_file: train.yaml
  params:
    vehicle: passenger
    speed: 50.0
    track_class: 5
    wait_for_command: true
controller:
  kind: fuzzy
  params:
    plant: train
    # inputs: secondary_front_z, secondary_front_y, secondary_rear_z, secondary_rear_y
    joints: [carbody_z, carbody_y, carbody_z, carbody_y]
    e_gain: [1.0]          # 1/m: weak position feedback (the car body must follow the track's long waves)
    de_gain: [20.0]        # s/m: |v| = 5 cm/s saturates the fuzzy input
    u_gain: [10000.0]      # N at normalised output 1, per actuator
reference:
  kind: constant
  params:
    position: [0.0]
time: {mode: lockstep, dt: 0.002, duration: 20.0}
