# Fig. 3 of the paper: Velocity of the drive, (a) without disturbance, (b) harmonic disturbance
#   is added.
# A ROS 2 parameter file.  Node 'rig' holds the model parameters:
#   rig --ros-args --params-file fig03_drive.yaml
# starts the live rig in this configuration, and
#   stickslip run fig03_drive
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
    law: I
    rho: 1.0
    D_star: 0.0
    direction: forward_only   # the paper's restriction xi2' >= 0, eqs. (8)-(9)
study:
  ros__parameters:
    figure: '3'
    title: Velocity of the drive, (a) without disturbance, (b) harmonic disturbance is added
    laws: [I]
    quantities: [eta_dot]
    window: ['stop - 300 pi', 'stop + 60']
    cases:
      a: {title: without disturbance, parameters: {u: 0.0}}
      b:
        title: harmonic disturbance u = 0.1 is added
        # as in Figs. 9 and 10: integrated over 2400 pi, tau < 2000 pi omitted
        parameters: {u: 0.1, v: 2.4 pi}
        output_start: 2000 pi
    paper_statement: >-
      Only the velocity distribution eta'(tau) is affected by the existence of permanent
      disturbances (Fig. 3).
    note: >-
      Drive only: eta' = v + a tau + u alpha cos(alpha tau) up to the stop, 0 after it.
      Panel (b) is the drive of Figs. 9 and 10.
