# Fig. 12 of the paper: Simplified system (M -> 0, K -> inf) with Coulomb's law, permanent
#   disturbances.
# A ROS 2 parameter file.  Node 'rig' holds the model parameters:
#   rig --ros-args --params-file fig12_one_mass.yaml
# starts the live rig in this configuration, and
#   stickslip run fig12_one_mass
# runs the study.  'study' is a node name no node uses: rcl parses its
# ros__parameters (hence that form) and only stickslip reads them.
rig:
  ros__parameters:
    model: one_mass
    mu: 5.0                   # M/m
    sigma: 10.0               # K/k
    D: 0.01                   # internal damping d/(2 m omega0)
    v: 7.5398223686155035     # 2.4 pi: the drive stops at tau_s = -v/a = 2400 pi
    a: -0.001                 # deceleration of the drive, eq. (7)
    u: 0.1                    # harmonic permanent disturbance amplitude
    alpha: 0.85               # its frequency ratio (lowest natural frequency 0.92)
    setpoint: 0.0             # the paper's drive runs down to rest
    law: I
    rho: 1.0
    D_star: 0.0
    direction: forward_only   # the paper's restriction xi2' >= 0, eqs. (8)-(9)
study:
  ros__parameters:
    figure: '12'
    title: Simplified system (M -> 0, K -> inf) with Coulomb's law, permanent disturbances
    laws: [I]
    # the paper's Fig. 12 is (a) the model, (b) the contact force; the velocity is added
    quantities: [contact_force]
    extra_quantities: [xi2_dot]
    panels: {contact_force: b}
    captions:
      contact_force: Simplified system with Coulomb's law; (b) contact force for permanent disturbances
    output_start: 2000 pi
    window: ['stop - 300 pi', 'stop + 60']
    expect: {I: stick_slip}
    paper_statement: >-
      All preceding statements keep their validity in a qualitative sense. A qualitative
      difference lies in the fact of constant passive contact forces after the stop of the
      drive, because the damped vibration of mass M does no longer exist.
