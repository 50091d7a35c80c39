# Fig. 13 of the paper: Velocity versus time for law (III) with D > D* (D = 0.03).
# A ROS 2 parameter file.  Node 'rig' holds the model parameters:
#   rig --ros-args --params-file fig13_law_iii_damped.yaml
# starts the live rig in this configuration, and
#   stickslip run fig13_law_iii_damped
# runs the study.  'study' is a node name no node uses: rcl parses its
# ros__parameters (hence that form) and only stickslip reads them.
rig:
  ros__parameters:
    model: two_mass
    mu: 5.0                   # M/m
    sigma: 10.0               # K/k
    D: 0.03                   # internal damping d/(2 m omega0)
    v: 0.9424777960769379     # 0.3 pi: the drive stops at tau_s = -v/a = 300 pi
    a: -0.001                 # deceleration of the drive, eq. (7)
    u: 0.0                    # harmonic permanent disturbance amplitude
    alpha: 0.85               # its frequency ratio (lowest natural frequency 0.92)
    setpoint: 0.0             # the paper's drive runs down to rest
    law: III
    rho: 1.0
    D_star: 0.02
    direction: forward_only   # the paper's restriction xi2' >= 0, eqs. (8)-(9)
study:
  ros__parameters:
    figure: '13'
    title: Velocity versus time for law (III) with D > D* (D = 0.03)
    laws: [III]
    # the paper's Fig. 13 shows the velocity only; the contact force is added
    quantities: [xi2_dot]
    extra_quantities: [contact_force]
    captions:
      xi2_dot: >-
        Velocity versus time for the law (III) with D > D*; (a) undisturbed, (b) sudden
        disturbance, (c) permanent disturbance
    window: ['stop - 300 pi', 'stop + 60']
    cases:
      a:
        title: undisturbed
        # the same seeded kick as Fig. 4: at D = 0.03 it decays (trivially stable)
        perturbation: {size: 1.0e-4, seed: 0}
        expect: {III: sliding}
      b:
        title: sudden disturbance at eta0' = 0.15 pi
        disturbance: {type: stop, drive_velocity: 0.15 pi}
        expect: {III: stick_slip}
        note: >-
          eta0' is not given for Fig. 13b; 0.15 pi as in Fig. 6. "Results similar to those of
          all other laws" is read as stick-slip (laws II, III, IV all stick-slip after a low
          enough sudden disturbance).
      c:
        title: permanent disturbance u = 0.1
        parameters: {u: 0.1, v: 2.4 pi}
        output_start: 2000 pi
        expect: {III: stick_slip}
    paper_statement: >-
      This transition occurs for a constant D* = 0.02 at a value D = 0.0277. For D = 0.03 the
      trivial solution for law (III) becomes stable in the small (Fig. 13a). A sudden finite
      disturbance (Fig. 13b) and permanent disturbances (Fig. 13c) lead to results similar to
      those of all other laws.
