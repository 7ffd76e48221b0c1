# 3PRR parallel rehabilitation robot (prr3 paper, Table 3 and Section 5).
# Geometry and the choices behind it: docs/prr3.md.
/**/prr3_plant:
  ros__parameters:
    a: 0.8                      # jacks' course (rail length / stroke) [m]
    b: 0.2                      # platform radius [m]
    l: 0.5                      # link length [m]
    platform_mass: 1.0          # M [kg]
    link_mass: 0.1              # m [kg]
    g: 9.8                      # [m/s^2], along -y of the paper frame
    link_inertia_factor: 0.08333333333333333  # 1/12 about the link CoM (Eq. 9 prints 1/3, see docs)
    platform_inertia_factor: 0.5               # disk, Eq. 9
    load_force: 20.0            # patient load on the platform, along -y (Section 5) [N]
    disturbance: none           # none | pulse | impulse (sudden patient movement)
    disturbance_force: [0.0, -20.0, 0.0]
    disturbance_moment: 0.0
    disturbance_time: 2.0
    disturbance_duration: 0.1
    initial_pose: [0.35, 0.0, 0.0]   # y, z, roll psi at t = 0 (matches the rehab reference)
    initial_velocity: [0.0, 0.0, 0.0]
    branches: [1, 1, -1]        # sign of cos(alpha_i); legs 2 and 3 opposite
    substeps: 1
    projection_tol: 1.0e-12
    singular_cond: 10000.0
