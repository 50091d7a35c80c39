# Fig. 11 of the paper: Stick-slip for Coulomb's law for a disturbance at eta0' = 0.5 pi and a
#   = -0.01.
# A ROS 2 parameter file.  Node 'rig' holds the model parameters:
#   rig --ros-args --params-file fig11_coulomb_large_deceleration.yaml
# starts the live rig in this configuration, and
#   stickslip run fig11_coulomb_large_deceleration
# runs the study.  'study' is a node name no node uses: rcl parses its
# ros__parameters (hence that form) and only stickslip reads them.
rig:
  ros__parameters:
    model: two_mass
    mu: 5.0                   # M/m
    sigma: 10.0               # K/k
    D: 0.01                   # internal damping d/(2 m omega0)
    v: 9.42477796076938       # 3 pi: the drive stops at tau_s = -v/a = 300 pi
    a: -0.01                  # deceleration of the drive, eq. (7)
    u: 0.0                    # harmonic permanent disturbance amplitude
    alpha: 0.85               # its frequency ratio (lowest natural frequency 0.92)
    setpoint: 0.0             # the paper's drive runs down to rest
    law: I
    rho: 1.0
    D_star: 0.0
    direction: forward_only   # the paper's restriction xi2' >= 0, eqs. (8)-(9)
study:
  ros__parameters:
    figure: '11'
    title: Stick-slip for Coulomb's law for a disturbance at eta0' = 0.5 pi and a = -0.01
    laws: [I]
    panels: {xi2_dot: a, contact_force: b}
    window: ['stop - 300 pi', 'stop + 60']
    disturbance: {type: stop, drive_velocity: 0.5 pi}
    cases:
      paper:
        title: a = -0.01, v = 3 pi
        expect: {I: stick_slip}
        note: >-
          v = 3 pi keeps the 300 pi range before the stop (section 5: v follows from a and
          the time range); this is why Fig. 11a has a different velocity scale.
      reference:
        title: a = -0.001, v = 0.6 pi, the same eta0' = 0.5 pi
        reference: true
        parameters: {a: -0.001, v: 0.6 pi}
        window: ['0', 'stop + 60']
        expect: {I: sliding}
        note: >-
          The paper's deceleration with the same eta0': Coulomb's exception (section 6); v =
          0.6 pi because eta0' = 0.5 pi must be reached before the stop.
    paper_statement: >-
      A large deceleration gives rise to stick-slip after a finite disturbance even for
      Coulomb's law. The disturbance occurs at a driving velocity eta0' = 0.5 pi, but the
      deceleration a = -0.01 is ten times larger than before.
