# Mamdani fuzzy controller (prr3 paper, Section 4, Table 2) tuned for the 3PRR with the
# 20 N load. The paper prints no widths or gains; these are ours (docs/fuzzy.md).
/**/fuzzy_controller:
  ros__parameters:
    plant: prr3
    reference: rehab
    e_gain: [100.0]       # |e| = 10 mm saturates the error input
    de_gain: [1.0]        # |e'| = 1 m/s saturates the rate input
    u_gain: [400.0]       # slider force at normalised output 1 [N]
    sigma_in: 0.21233045007200477    # 0.25 / sqrt(2 ln 2): neighbouring sets cross at 0.5
    sigma_out: 0.10616522503600238   # 0.125 / sqrt(2 ln 2)
    resolution: 201
    u_offset: [0.0]
