# Default parameters of the rig node (stickslip_ros/rig_node.py): a plausible lab rig in SI units
# whose dimensionless groups are the paper's (section 4, law II, decelerating drive, u = 0).
#
#   ros2 run stickslip_ros rig --ros-args --params-file config/rig.yaml [-p name:=value ...]
#
# Scales (section 3; read-only while the node runs):
#   omega0 = sqrt(k/m) = 100 rad/s    tau = omega0 t: 1 s of wall time is tau = 100 (at
#                                      real_time_factor 1); the paper's last 300 pi before the
#                                      drive stops (tau_s = -v/a = 300 pi) takes 9.42 s
#   X0 = R_S/k = 1 mm                 xi = x / X0
# Physical values that follow from the groups (PhysicalParameters.from_dimensionless):
#   M = mu m = 5 kg        K = sigma k = 1e5 N/m      d = 2 D m omega0 = 2 N s/m
#   R_D = rho R_S = 7.5 N  C = 2 D* m omega0 = 0 N s/m
#   V = v X0 omega0 = 0.0942 m/s (0.03 pi)   A = a X0 omega0^2 = -0.01 m/s^2
#   U = u X0 = 0 m         Omega = alpha omega0 = 85 rad/s
rig:
  ros__parameters:
    # --- scales [SI]
    m: 1.0                   # [kg] mass of the frictional device
    k: 10000.0               # [N/m] coupling spring between the masses
    R_S: 10.0                # [N] static friction threshold
    # --- system (dimensionless groups)
    model: two_mass          # two_mass (Fig. 2) | one_mass (Fig. 12)
    mu: 5.0                  # M/m
    sigma: 10.0              # K/k
    D: 0.01                  # d/(2 m omega0), internal damping
    # --- drive, eq. (7)
    v: 0.9424777960769379    # V/(X0 omega0) = 0.3 pi, drive velocity at tau = 0
    a: -0.001                # A/(X0 omega0^2); the drive velocity ramps at |a| to the setpoint
    u: 0.0                   # U/X0, harmonic permanent disturbance (0.1 in section 7)
    alpha: 0.85              # Omega/omega0
    setpoint: 0.0            # target drive velocity, dimensionless (the paper's run: 0)
    # --- friction, eq. (1); the law's preset fixes rho and D_star (custom: give both)
    law: 'II'                # I | II | III | IV | custom
    rho: 0.75                # R_D/R_S
    D_star: 0.0              # C/(2 m omega0)
    direction: forward_only  # forward_only (eqs. 8-9) | bidirectional (eq. 1)
    perturbation_size: 0.0   # seeded tiny initial kick (law III, Fig. 4), applied at reset
    perturbation_seed: 0
    # --- real time and interfaces
    units: si                # si: m, m/s, N | dimensionless: xi, xi', F; stamps are seconds
    tick_rate: 1000.0        # [Hz] integration and publishing tick (see README: sustained here)
    real_time_factor: 1.0    # simulated seconds per wall second
    publish_clock: true      # /clock with the simulation time
    start_paused: false      # true: lockstep through ~/step
    realtime_priority: 10    # SCHED_FIFO priority of the tick thread (0: normal scheduling);
                             # without the privilege the node warns and runs normally
    input_limit: 10000.0     # largest accepted |input|, dimensionless
    record: false            # MCAP recording (also ~/record)
    record_path: ''          # '' = sessions/<UTC timestamp>.mcap
    record_queue_size: 100000
    # --- Foxglove (README, "Foxglove"): the topics, inputs, parameters and services over a
    # WebSocket without authentication
    foxglove: true           # false: no server
    foxglove_host: 127.0.0.1 # beyond the loopback interface anyone who reaches it drives the rig
    foxglove_port: 8765      # 0: a free port
    # --- ros2_control's topic interface (docs/ros2_control.md): the joint names of its tag
    hw_drive_joint: drive    # ~/hw/joint_commands: its velocity is the drive setpoint
    hw_slider_joint: slider  # mass m, states only
    # --- the drive's actuator limits, dimensionless as a and setpoint (0: none)
    drive_velocity_limit: 0.0      # a topic setpoint beyond it is limited (its event says so)
    drive_acceleration_limit: 0.0  # the ramp runs at exactly |a|: an a beyond it is refused
    # --- instruments (~/measured/..., and ~/hw/joint_states once one is on): all off.
    # Per quantity x1, x2, x1_dot, x2_dot, contact_force, drive_force, in the units above:
    #   instrument.<quantity>.noise / bias / drift (per sqrt(s)) / resolution,
    #   .sample_rate [Hz] / .bandwidth [Hz] / .latency [ticks],
    #   .fault (none | stuck | dropout | offset | drift) with .fault_value
    # e.g.  instrument: {contact_force: {bandwidth: 200.0, noise: 0.01}}
    instruments_seed: 0      # seeds every noise and drift (read-only)
