"""
The plain arrays the compiled kernel works on: what each index means.

The integrator's state between phases is packed into one float vector (``ST_*``), a mode
system into rows of per-system arrays (``SYS_*``), the parameters the switching rules read
into ``PRM_*``, and each event the kernel produces into one row of an event buffer
(``EV_*``).  Codes name the ends of a phase (``END_*``, the reasons of ``switching``), the
events (``KIND_*``) and what a kernel call stopped for (``STOP_*``).
"""

# the state vector
(ST_TAU0_HI, ST_TAU0_LO, ST_OFF_HI, ST_OFF_LO, ST_S, ST_NOW, ST_W, ST_TARGET, ST_RATE,
 ST_RUNNING, ST_U, ST_ALPHA, ST_RAMP_HI, ST_RAMP_LO, ST_RAMP_W, ST_MODE, ST_INADMISSIBLE,
 ST_STICKS, ST_END_S, ST_END_REASON, ST_END_TOUCH, ST_THETA0, ST_POS, ST_FINISHED,
 ST_ZERO_LENGTH, ST_EVENTS, ST_SPLIT_A, ST_SPLIT_B, ST_CAUSE, ST_TAU_AT_END) = range(30)
ST_X = 30           # the full relative state [xi1, xi2, xi1', xi2', eta], 5 entries
ST_BUILDS = 35      # phases built (a new one to hand to the Python layer)
ST_SIZE = 36

# per mode system (index mode + 1): scalars, the rows of x, the phase map, modes, grid table
SYS_N, SYS_K, SYS_H, SYS_RESTART, SYS_GROWTH, SYS_PANEL = range(6)
SYS_SIZE = 6
MAX_N = 4
MAX_COLUMNS = 5 + 2 * MAX_N            # columns of a phase's real form R
MAX_MAP_COLUMNS = MAX_N + 36           # z = [x0, f, sin(theta0) f, cos(theta0) f]
MAX_TABLE_ROWS = 5 + 3 * MAX_N + 1     # ScanGrid.extended

# parameters the rules read
PRM_STATIC, PRM_BIDIRECTIONAL, PRM_ONE_MASS, PRM_SIGMA, PRM_D, PRM_AUDIT = range(6)
PRM_SIZE = 6

# work counters (int64): search counters of ``kernel.search``, then phases finished
WORK_PHASES = 3
WORK_SIZE = 4

# phase ends (the reasons of switching.PhaseEnd), and a settle's cause from outside
END_UNKNOWN, END_RESTART, END_SETPOINT, END_ZERO_VELOCITY = -1, 0, 1, 2
END_BREAKAWAY_FORWARD, END_BREAKAWAY_BACKWARD, END_INADMISSIBLE = 3, 4, 5
CAUSE_EXTERNAL, CAUSE_DRIVE_STOP, CAUSE_SETPOINT_REACHED = 6, 7, 8
END_NAMES = {END_RESTART: 'restart', END_SETPOINT: 'setpoint',
             END_ZERO_VELOCITY: 'zero_velocity', END_BREAKAWAY_FORWARD: 'breakaway_forward',
             END_BREAKAWAY_BACKWARD: 'breakaway_backward', END_INADMISSIBLE: 'inadmissible'}
END_CODES = {name: code for code, name in END_NAMES.items()}
CAUSE_NAMES = {**END_NAMES, CAUSE_DRIVE_STOP: 'drive_stop',
               CAUSE_SETPOINT_REACHED: 'setpoint_reached'}

# the event buffer: one row per event
(EV_TAU, EV_KIND, EV_BEFORE, EV_AFTER, EV_SNAP_MODE, EV_OFF_HI, EV_OFF_LO, EV_CAUSE,
 EV_FLAGS) = range(9)
EV_Y = 9            # the outputs there (equations.OUTPUTS), 7 entries
EV_VALUE = 16       # the drive velocity of a drive stop or setpoint reached
EV_SIZE = 17
EVENT_CAPACITY = 512
KIND_MODE, KIND_TOUCH, KIND_INADMISSIBLE = 0, 1, 2   # mode change: named by the new mode
KIND_DRIVE_STOP, KIND_SETPOINT_REACHED = CAUSE_DRIVE_STOP, CAUSE_SETPOINT_REACHED
FLAG_DEGENERATE, FLAG_REVERSAL, FLAG_TOUCH = 1, 2, 4

# kernel actions and why a call returned
RUN, SETTLE, SEARCH, START = 0, 1, 2, 3
(STOP_INSIDE, STOP_BUDGET, STOP_DIVERGED, STOP_CHATTER, STOP_SPLIT_LIMIT, STOP_BUFFER,
 STOP_DONE) = range(7)
