# Fig. 6 of the paper: Sudden disturbance xi2' := 0 at eta0' = 0.15 pi, (a) velocity, (b)
#   contact force.
# A ROS 2 parameter file.  Node 'rig' holds the model parameters:
#   rig --ros-args --params-file fig06_sudden_stop.yaml
# starts the live rig in this configuration, and
#   stickslip run fig06_sudden_stop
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
    law: II
    rho: 0.75
    D_star: 0.0
    direction: forward_only   # the paper's restriction xi2' >= 0, eqs. (8)-(9)
study:
  ros__parameters:
    figure: '6'
    title: Sudden disturbance xi2' := 0 at eta0' = 0.15 pi, (a) velocity, (b) contact force
    laws: [I, II, III, IV]
    panels: {xi2_dot: a, contact_force: b}
    window: ['stop - 300 pi', 'stop + 60']
    disturbance: {type: stop, drive_velocity: 0.15 pi}
    expect: {I: sliding, II: stick_slip, III: stick_slip, IV: sliding}
    paper_statement: >-
      Unstationary stick-slip is induced for laws (II) and (III). Both the other cases show
      permanent sliding with damped vibrations following the disturbance.
    note: >-
      The stop starts a stick phase only where the passive force it needs, F = -rho - a -
      2 (D - D*) xi2' with xi2' = 0.15 pi the velocity just before it (eqs. 8-10), lies inside
      +-1: law I (rho = 1, D* = 0) needs -1.0084 and breaks away at once, so its stop forces
      no stick; law III (rho = 1, D* = 0.02 > D) needs -0.9896 and sticks, as laws II (-0.758)
      and IV (-0.777) do.
