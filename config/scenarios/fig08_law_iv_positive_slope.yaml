# Fig. 8 of the paper: Stick-slip for a modified law (IV) with D* = +0.02 at eta0' = 0.15 pi.
# A ROS 2 parameter file.  Node 'rig' holds the model parameters:
#   rig --ros-args --params-file fig08_law_iv_positive_slope.yaml
# starts the live rig in this configuration, and
#   stickslip run fig08_law_iv_positive_slope
# runs the study.  'study' is a node name no node uses: rcl parses its
# ros__parameters (hence that form) and only stickslip reads them.
rig:
  ros__parameters:
    model: two_mass
    mu: 5.0                   # M/m
    sigma: 10.0               # K/k
    D: 0.01                   # internal damping d/(2 m omega0)
    v: 0.9424777960769379     # 0.3 pi: the drive stops at tau_s = -v/a = 300 pi
    a: -0.001                 # deceleration of the drive, eq. (7)
    u: 0.0                    # harmonic permanent disturbance amplitude
    alpha: 0.85               # its frequency ratio (lowest natural frequency 0.92)
    setpoint: 0.0             # the paper's drive runs down to rest
    law: custom
    rho: 0.75
    D_star: 0.02
    direction: forward_only   # the paper's restriction xi2' >= 0, eqs. (8)-(9)
study:
  ros__parameters:
    figure: '8'
    title: Stick-slip for a modified law (IV) with D* = +0.02 at eta0' = 0.15 pi
    laws: [custom]
    panels: {xi2_dot: a, contact_force: b}
    window: ['stop - 300 pi', 'stop + 60']
    disturbance: {type: stop, drive_velocity: 0.15 pi}
    expect: {custom: stick_slip}
    paper_statement: >-
      A plot for D* = 0.02, eta0' = 0.15 pi, keeping all other parameters unchanged. The
      stick-slip region of the motion resembles the one in Fig. 7 with D* = -0.02.
