# Four-bar linkage with clearance and compliant joints (fourbar-clearance-compliant paper).
# Tables 1-3 of the paper as the defaults (see docs/fourbar.md for the physically odd values:
# link 2 at 0.01 m and 1.405 kg, Poisson 0.5, Theta = 441 pi/180 read as printed).
# lengths = [l1 ground, l2 crank, l3 coupler, l4 rocker]; masses = [m2, m3, m4].
/**/fourbar_plant:
  ros__parameters:
    configuration: clearance   # joint configuration
    lengths: [0.08, 0.01, 0.075, 0.055]   # m, [l1 ground, l2 crank, l3 coupler, l4 rocker] (Table 1)
    masses: [1.405, 7.866, 6.407]   # kg, [m2, m3, m4] (Table 1)
    com_ratios: [0.5, 0.5, 0.5]   # centre of mass at a_i l_i along link i (Table 1 a)
    inertia_model: slender_rod   # 'slender_rod': I_G = m l^2 / 12 (Table 1 gives none); 'given': use inertias
    inertias: [1.170833e-05, 3.687188e-03, 1.615097e-03]   # kg m^2, centroidal inertias [I2, I3, I4] (inertia_model: given)
    gravity: 9.81   # m/s^2, gravity along -y of the mechanism plane
    branch: 1   # assembly: +1 coupler-rocker joint left of B->O4, -1 right
    bearing_radius: 0.001   # m, bearing radius R_B (Table 2)
    clearance: 0.0005   # m, radial clearance c = R_B - R_J (Table 2)
    restitution: 0.9   # restitution coefficient c_e (Table 2)
    youngs_modulus: [207000000000.0, 207000000000.0]   # Pa, [journal, bearing] Young modulus (Table 2)
    poisson: [0.5, 0.5]   # [journal, bearing] Poisson ratio (Table 2 prints 0.5)
    contact_geometry: conformal   # Eq. 3 radius: 'conformal' R_B R_J/(R_B-R_J) or 'external' R_B R_J/(R_B+R_J) as printed
    contact_stiffness: 0.0   # N/m^1.5, Hertz stiffness K; 0 = from the materials (Eqs. 3-4)
    contact_exponent: 1.5   # Hertz exponent n
    min_impact_velocity: 0.0001   # m/s, floor on delta_dot(-) in the damping term (grazing contacts)
    continuous_contact_time: 0.005   # s, a contact lasting longer than this is continuous contact
    compliant_stiffness: 4.05   # N m/rad, K1 torsional stiffness of the compliant joint crank-coupler (Table 3)
    compliant_stiffness_2: 4.05   # N m/rad, K2 coupler-rocker (two_compliant only; 0 = one compliant joint)
    compliant_from_geometry: false   # compute K1 (and K2) from Eq. 10 with the compliant_* geometry
    compliant_youngs: 207000000000.0   # Pa, compliant hinge Young modulus (Table 3)
    compliant_width: 0.01   # m, hinge width w (Table 3)
    compliant_thickness: 0.001   # m, hinge thickness t (Table 3)
    compliant_radius: 0.1981   # m, hinge curvature radius R (Table 3)
    compliant_arc_angle: 0.1075   # rad, hinge arc angle dtheta (not in Table 3; 0.1075 rad gives K = 4.05)
    drive: profile   # 'profile': theta2 = Theta cos(w t) + theta02 (Eq. 19); 'command': crank angle from the position command
    amplitude_deg: 441.0   # deg, Theta (Eq. 19; the printed 441 pi/180 rad, see docs/fourbar.md)
    theta0: 2.1   # rad, theta02, crank angle offset (Eq. 19)
    crank_speed_rpm: 70.0   # rpm, crank oscillation frequency w
    rtol: 1.0e-08   # relative tolerance of the adaptive integrator
    atol: 1.0e-10   # absolute tolerance (rad, rad/s)
    max_substep: 0.001   # s, largest internal step
    marker_exaggeration: 10.0   # scale of the clearance drawing in the markers (0.5 mm drawn as 5 mm)
