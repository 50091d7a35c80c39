# Fig. 4, 5 of the paper: Velocities (Fig. 4) and contact forces (Fig. 5) versus time for the
#   undisturbed system.
# A ROS 2 parameter file.  Node 'rig' holds the model parameters:
#   rig --ros-args --params-file fig04_05_undisturbed.yaml
# starts the live rig in this configuration, and
#   stickslip run fig04_05_undisturbed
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
    figure: '4, 5'
    title: Velocities (Fig. 4) and contact forces (Fig. 5) versus time for the undisturbed system
    laws: [I, II, III, IV]
    captions:
      xi2_dot: Velocities versus time for the undisturbed system
      contact_force: Contact forces versus time for the undisturbed system
    window: ['stop - 300 pi', 'stop + 60']
    # The exact integrator has no numerical noise: law III's instability (growth rate 0.0115
    # per unit tau) grows from this seeded kick of the four state components instead.  1e-4
    # puts the stick-slip onset about 67 pi before the stop (1e-6 would give 4 sticks in the
    # last 6 pi only).
    perturbation: {size: 1.0e-4, seed: 0, laws: [III]}
    expect: {I: sliding, II: sliding, III: stick_slip, IV: sliding}
    note: >-
      Law III grows from a seeded kick of size 1e-4 (seed 0) of all four state components:
      the exact integrator has no numerical noise, and at the growth rate 0.0115 a kick of
      1e-6 starts stick-slip only 6 pi before the stop (4 sticks), 1e-4 about 67 pi before it,
      so the exponential growth and the onset both show in the window as the paper describes.
      Laws I, II, IV run without it (they stay sliding with it too, see the tests).
    paper_statement: >-
      The trivial solution is stable in the small for the laws (I), (II) and (IV). Law (III)
      shows an exceptional behaviour. The trivial solution is unstable because of unavoidable
      numerical disturbances. When the velocity becomes zero, stick-slip is initiated. Except
      for law III the contact forces clearly exhibit the state sliding up to the stop of the
      drive. At this point, they change from active to passive with a jump.
