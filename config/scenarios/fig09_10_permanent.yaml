# Fig. 9, 10 of the paper: Velocity (Fig. 9) and contact force (Fig. 10) versus time for
#   permanent disturbances.
# A ROS 2 parameter file.  Node 'rig' holds the model parameters:
#   rig --ros-args --params-file fig09_10_permanent.yaml
# starts the live rig in this configuration, and
#   stickslip run fig09_10_permanent
# runs the study.  'study' is a node name no node uses: rcl parses its
# ros__parameters (hence that form) and only stickslip reads them.
rig:
  ros__parameters:
    model: two_mass
    mu: 5.0                   # M/m
    sigma: 10.0               # K/k
    D: 0.01                   # internal damping d/(2 m omega0)
    v: 7.5398223686155035     # 2.4 pi: the drive stops at tau_s = -v/a = 2400 pi
    a: -0.001                 # deceleration of the drive, eq. (7)
    u: 0.1                    # harmonic permanent disturbance amplitude
    alpha: 0.85               # its frequency ratio (lowest natural frequency 0.92)
    setpoint: 0.0             # the paper's drive runs down to rest
    law: II
    rho: 0.75
    D_star: 0.0
    direction: forward_only   # the paper's restriction xi2' >= 0, eqs. (8)-(9)
study:
  ros__parameters:
    figure: '9, 10'
    title: Velocity (Fig. 9) and contact force (Fig. 10) versus time for permanent disturbances
    laws: [I, II, III, IV]
    captions:
      xi2_dot: Velocity versus time for permanent disturbances
      contact_force: Contact force versus time for permanent disturbances
    # Integrated over 2400 pi; results for tau < 2000 pi are omitted; the plots start 300 pi
    # before the stop of the drive, as before.
    output_start: 2000 pi
    window: ['stop - 300 pi', 'stop + 60']
    expect: {I: stick_slip, II: stick_slip, III: stick_slip, IV: stick_slip}
    # "approximately the same": every law within 25 % of the four-law mean.
    same_count_tolerance: 0.25
    paper_statement: >-
      The number of stick phases are approximately the same in all cases. Even the global
      shape of the velocity distribution looks similar. Coulomb's law is no longer an
      exceptional case.
    note: >-
      v = 2.4 pi so that the drive stops at 2400 pi (the paper's "time of integration");
      the other reading, a stop at 2300 pi with the plot from 2000 pi, gives the same counts
      within 1.
