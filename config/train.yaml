# Train car body on irregular track (train-sperling-track-irregularity paper).
# Defaults = Tables 3-4 of the paper where they give a value (with the corrected readings of
# docs/train.md: bogie frame 2296.3 kg, secondary kz = 1.71e6 N/m total over four air springs),
# otherwise the literature source named in each comment:
#   [MB]  S. Iwnicki, 'The Manchester Benchmarks for Rail Vehicle Simulation', Vehicle System
#         Dynamics Suppl. 31 (1999) -- vehicle 1 (passenger coach): inertias, spacings;
#   [HB]  S. Iwnicki (ed.), Handbook of Railway Vehicle Dynamics, CRC 2006 -- typical coach damper rates;
#   [OB]  A. Orlova, Y. Boronenko, 'The anatomy of railway vehicle running gear', ch. 3 of the
#         Handbook (2006) -- three-piece bogie 18-100: 7 double springs per set, wedges on 2, 45 deg,
#         wheelbase 1.85 m, RU1 wheelset ~1.25 t;
#   [FRA] the FRA PSD fit in the form of W. Zhai, Vehicle-Track Coupled Dynamics (2020), k = 0.25;
#   (estimate): a rigid-box / slender-bar estimate, no source (docs/train.md).
# Parameters of the generic plant node (dt, duration, wait_for_command...) go beside these.
# Section '/**' (not 'train_plant'): the node runs in the /train namespace, and a params
# file key 'train_plant' only matches a node /train_plant, so `train_plant --ros-args
# --params-file config/train.yaml` would silently ignore it; '/**' matches both there and
# in admt_ros.core.params.load_params_yaml (the batch path and the harness).
/**:
  ros__parameters:
    wait_for_command: false   # plant-node parameter: free-run (the train needs no controller; the batch path ignores it)
    vehicle: passenger   # vehicle model
    speed: 50.0   # m/s, running speed v
    track_class: 5   # US FRA track class of Table 5 (1 worst ... 6 best)
    wavelength_band: [1.524, 304.8]   # m, irregularity wavelength band [min, max] (FRA limits)
    psd_k: 0.25   # factor k of the FRA PSD form (0.25 in the vehicle-track literature)
    irregularities: [vertical, alignment, crosslevel]   # irregularity channels applied
    track_seed: 0   # random seed of the irregularity phases
    track_length: 20000.0   # m, length of the generated (periodic) track
    track_ds: 0.0   # m, track grid step (0: min(0.25 m, shortest wavelength / 8))
    lead_in: 50.0   # m, irregularity faded in over the first metres (start in equilibrium)
    profile_csv: ''   # measured profile CSV (s, vertical, alignment, crosslevel in m); empty: FRA
    imu_gravity: false   # add gravity as an accelerometer senses it (REP 145 specific force)
    # wheel-rail contact (docs/train.md section 9): track_following (wheelsets tied to the rails
    # through the track lateral stiffness) or creep (yaw freedom, Kalker creep, conicity, flange)
    wheelset_model: track_following
    creep_law: shen_hedrick_elkins   # or linear (Kalker without saturation)
    wheel_rail_friction: 0.3   # mu: creep saturation and Nadal limit (dry rail, estimate)
    creep_factor: 1.0   # factor on Kalker's creep coefficients (1: the theory)
    rail_head_radius: 0.3   # m, rail head transverse radius for the Hertz ellipse (UIC60)
    tread_contact_angle: 0.025   # rad, contact angle of the centred wheelset: rail inclination 1:40
    contact_angle_parameter: 0.0   # epsilon of the equivalent profile (delta_l - delta_r = 2 eps y / b); 0: = the conicity (knife-edge rails)
    flange_height: 0.028   # m, flange height: derailment bound of the flange penetration h / tan(flange_angle)
    flange_angle: 70.0   # deg, flange angle for the Nadal limit
    passenger:
      carbody_mass: 33250.0   # kg, car body mass (Table 3)
      carbody_inertia: [56800.0, 1970000.0, 1970000.0]   # kg m^2, car body Ixx, Iyy, Izz ([MB])
      bogie_mass: 2296.3   # kg, bogie frame mass (Table 3 prints 22963: decimal point lost)
      bogie_inertia: [1722.0, 1476.0, 3067.0]   # kg m^2, bogie frame Ixx, Iyy, Izz ([MB])
      wheelset_mass: 2150.0   # kg, wheelset mass (Table 3)
      wheelset_roll_inertia: 1120.0   # kg m^2, wheelset roll inertia Ixx ([MB])
      wheel_radius: 0.46   # m, wheel radius (Table 3)
      primary_stiffness: [40800000.0, 4560000.0, 1400000.0]   # N/m, primary kx, ky, kz per axle box (Table 3)
      primary_damping: [0.0, 0.0, 4000.0]   # N s/m, primary cx, cy, cz per axle box ([MB]: 4 kN s/m vertical)
      secondary_stiffness: [350000.0, 350000.0, 427500.0]   # N/m, secondary kx, ky, kz per air spring (Table 3; kz = 1.71e6/4: Table 3 gives the total of the four springs)
      secondary_damping: [0.0, 16000.0, 20000.0]   # N s/m, secondary cx, cy, cz per air spring position (cy: one 32 kN s/m lateral damper per bogie split over 2 positions; cz 20 kN s/m; typical coach values, [HB])
      track_stiffness: [18000000.0, 44000000.0]   # N/m, track lateral, vertical stiffness under each wheel (Table 3)
      track_damping: [100000.0, 400000.0]   # N s/m, track lateral, vertical damping under each wheel (Table 3)
      bogie_semi_spacing: 9.5   # m, half the distance between bogie centres ([MB])
      semi_wheelbase: 1.28   # m, half the bogie wheelbase ([MB])
      contact_semi_spacing: 0.75   # m, half the lateral distance of the wheel-rail contacts (standard gauge)
      primary_semi_spacing: 1.0   # m, half the lateral distance of the axle-box springs
      secondary_semi_spacing: 1.0   # m, half the lateral distance of the air springs
      carbody_cg_height: 1.8   # m, car body CoG above the rail head
      bogie_cg_height: 0.6   # m, bogie frame CoG above the rail head
      secondary_height: 0.9   # m, air spring (secondary) height above the rail head
      floor_height: 1.2   # m, car body floor (IMU) above the rail head
      wheelset_yaw_inertia: 1120.0   # kg m^2, wheelset yaw inertia (creep model; [MB])
      conicity: 0.15   # equivalent conicity (creep model; new S1002/UIC60-like, estimate)
      flange_clearance: 0.007   # m, lateral play to flange contact (creep model; estimate)
    freight:
      carbody_mass: 90000.0   # kg, car body mass, loaded (Table 4)
      carbody_inertia: [119000.0, 1250000.0, 1280000.0]   # kg m^2, car body Ixx, Iyy, Izz: uniform box 12.7 x 3.1 x 2.5 m of 90 t (estimate, no source)
      bolster_mass: 596.2   # kg, bolster mass (Table 4)
      bolster_roll_inertia: 310.0   # kg m^2, bolster roll inertia: slender bar of 2.5 m (estimate)
      sideframe_mass: 526.3   # kg, side frame mass with springs (Table 4)
      sideframe_pitch_inertia: 253.0   # kg m^2, side frame pitch inertia: slender bar of 2.4 m (estimate)
      wedge_mass: 21.6   # kg, friction wedge mass (Table 4; wedge inertia ignored as in the paper, mass lumped into the bolster)
      wheelset_mass: 1250.0   # kg, wheelset mass (RU1-950 wheelset, [OB])
      wheelset_roll_inertia: 700.0   # kg m^2, wheelset roll inertia (m r_g^2, r_g = 0.75 m; estimate)
      wheel_radius: 0.475   # m, wheel radius (Table 4)
      spring_stiffness: [643000.0, 632000.0]   # N/m, lateral, vertical stiffness of one (double) spring (Table 4)
      springs_per_set: 7   # double springs per spring set (18-100 bogie: 7) [OB]
      wedge_springs_per_set: 2   # double springs of a set that carry the two wedges (18-100: 2) [OB]
      wedge_mu: 0.3   # wedge friction coefficient (Table 4)
      wedge_angle: 45.0   # deg, wedge angle from the vertical (18-100: 45 deg) [OB]
      wedge_lateral_factor: 1.0   # lateral wedge friction force as a fraction of the vertical one (assumption)
      friction_velocity: 0.01   # m/s, smoothing velocity v_eps of the Coulomb law F0 tanh(v/v_eps)
      axlebox_stiffness: 100000000.0   # N/m, axle-box contact stiffness, vertical and lateral (Table 4)
      axlebox_damping: 30000.0   # N s/m, axle-box contact damping (Table 4)
      centre_plate_stiffness: 100000000.0   # N/m, centre plate / side bearing contact stiffness (taken = axle-box contact, Table 4)
      centre_plate_damping: 30000.0   # N s/m, centre plate contact damping (taken = axle-box contact)
      track_stiffness: [18000000.0, 44000000.0]   # N/m, track lateral, vertical stiffness under each wheel (Table 3; Table 4 gives none)
      track_damping: [100000.0, 400000.0]   # N s/m, track lateral, vertical damping under each wheel (Table 3)
      bogie_semi_spacing: 4.325   # m, half the bogie centre distance (4-axle gondola 12-132: 8.65 m)
      semi_wheelbase: 0.925   # m, half the 18-100 wheelbase of 1.85 m [OB]
      contact_semi_spacing: 0.75   # m, half the lateral distance of the wheel-rail contacts
      spring_set_semi_spacing: 1.018   # m, half the lateral distance of the spring sets / side frames (18-100: 2.036 m)
      side_bearing_semi_spacing: 0.762   # m, half the side-bearing spacing (body roll support on the bolster)
      carbody_cg_height: 2.0   # m, loaded car body CoG above the rail head (estimate)
      centre_plate_height: 0.8   # m, centre plate height above the rail head
      bolster_cg_height: 0.65   # m, bolster CoG height
      spring_set_height: 0.5   # m, spring set / wedge height
      sideframe_cg_height: 0.48   # m, side frame CoG height
      floor_height: 1.3   # m, wagon floor (IMU) above the rail head
      wheelset_yaw_inertia: 700.0   # kg m^2, wheelset yaw inertia (creep model; estimate)
      conicity: 0.2   # equivalent conicity (creep model; a worn freight wheel, estimate)
      flange_clearance: 0.009   # m, lateral play to flange contact (creep model; estimate)
      bolster_yaw_inertia: 310.0   # kg m^2, bolster yaw inertia (creep model; estimate)
      wedge_semi_spacing: 0.2   # m, half the fore-aft distance of a set's two wedges (creep model; estimate)
      centre_plate_friction_torque: 13200.0   # N m, centre-plate friction torque against bogie yaw (creep model; estimate)
      wedge_stick_stiffness: 100000000.0   # N/m, stuck wedge contact, in series with its slider (creep model; reading = Table 4 contact stiffness)
      centre_plate_stick_stiffness: 2000000.0   # N m/rad, stuck centre plate in yaw (creep model; reading)
      side_bearer_preload: 0.0   # N, per side bearer (creep model; 18-100: bearers with clearance)
      side_bearer_friction: 0.3   # side-bearer friction coefficient (creep model; estimate)
