"""The engine's array layout, in one place.

Every array the engine's loop and laws share is laid out by the constants here:

* the integrated vector ``y`` of one robot, length :data:`N_Y`: the six states in
  ``STATE_NAMES`` order (indices :data:`X` .. :data:`PHI_DOT`), then the world position
  ``X``, ``Y`` (:data:`WORLD_X`, :data:`WORLD_Y`);
* status codes (:data:`OK`, :data:`FALLEN`, :data:`DIVERGED`), index into :data:`STATUS`;
* :data:`MAX_SUBSTEP`, the default RK4 substep bound.
"""

from __future__ import annotations

from twipkit.names import N_INPUTS, N_STATES, STATE_INDEX

__all__ = [
           "DIVERGED",
           "FALLEN",
           "MAX_SUBSTEP",
           "N_INPUTS",
           "N_STATES",
           "N_Y",
           "OK",
           "PHI",
           "PHI_DOT",
           "PSI",
           "PSI_DOT",
           "STATUS",
           "WORLD_X",
           "WORLD_Y",
           "V",
           "X",
]

X = STATE_INDEX["x"]
V = STATE_INDEX["v"]
PSI = STATE_INDEX["psi"]
PSI_DOT = STATE_INDEX["psi_dot"]
PHI = STATE_INDEX["phi"]
PHI_DOT = STATE_INDEX["phi_dot"]
WORLD_X = N_STATES           # X' = v cos psi
WORLD_Y = N_STATES + 1       # Y' = v sin psi
N_Y = N_STATES + 2           # the integrated vector: the six states, then X, Y

OK, FALLEN, DIVERGED = 0, 1, 2
STATUS: tuple[str, ...] = ("ok", "fallen", "diverged")
"""Status names by code (the same strings as :data:`twipkit.sim.result.STATUSES`)."""

MAX_SUBSTEP = 1e-3           # s: default RK4 substep bound (DESIGN.md: <= 1 ms)

# ----------------------------------------------------------------------------- law codes
# plants
PLANT_NONLINEAR, PLANT_LINEAR = 0, 1
# controllers (state feedback, scheduled nearest / linear, PID family, LTI filter, table)
CTRL_SF, CTRL_SCHED_NEAREST, CTRL_SCHED_LINEAR, CTRL_PID, CTRL_LTI, CTRL_PLAYBACK = range(6)
# actuators
ACT_IDEAL, ACT_TORQUE, ACT_PWM = 0, 1, 2
# estimators: none (ideal sensing), the tilt-filter family, the linear observer (LQG)
EST_NONE, EST_TILT, EST_OBSERVER = 0, 1, 2
EST_GIVEN = 3        # the caller's estimate (XH): an estimator run in Python between ticks
FILTER_DIRECT, FILTER_COMPLEMENTARY, FILTER_KALMAN = 0, 1, 2

# ----------------------------------------------------------------------------- measurements
# one row per robot, MEASUREMENT_NAMES order (twipkit.estimation.base)
M_ACCEL_FORWARD, M_ACCEL_UP, M_GYRO_PITCH, M_GYRO_YAW, M_TILT, M_WHEEL_LEFT, \
    M_WHEEL_RIGHT = range(7)
N_MEAS = 7

# ----------------------------------------------------------------------------- sensors
S_ACC, S_GYRO, S_TILT, S_ENC = range(4)
N_SENSOR_KINDS = 4
SENSOR_KEYS: tuple[tuple[int, ...], ...] = (
    (M_ACCEL_FORWARD, M_ACCEL_UP), (M_GYRO_PITCH, M_GYRO_YAW), (M_TILT,),
    (M_WHEEL_LEFT, M_WHEEL_RIGHT))
# The per-robot sensor arrays (SR, SS, NK, NS) are laid out one row per field, the robots
# along the row (structure of arrays, as the tick loop's block array): the kernel's loops
# over a block's lanes read and write contiguous memory, and vectorise.
# noise (twipkit.sim.engine.rng): the keys NK (N_SENSOR_KINDS, NK_WIDTH, N) uint64, robot
# i's key of kind s in NK[s, :, i] (the key's low 64 and high 32 bits, the robot's counter
# word), and NS (N_SENSOR_KINDS, N) int64, the samples each sensor has taken (the counter's
# sample index)
NK_KEY0, NK_KEY1, NK_ROBOT = range(3)
NK_WIDTH = 3
# config row SC[kind] (shared by the batch)
SC_PRESENT, SC_PERIOD, SC_FAST = 0, 1, 2
ACC_HEIGHT, ACC_BIAS_F, ACC_BIAS_U, ACC_RANGE = 3, 4, 5, 6
GYRO_WALK, GYRO_TAU, GYRO_RANGE, GYRO_BIAS_P, GYRO_BIAS_Y = 3, 4, 5, 6, 7
TILT_TAU, TILT_RANGE = 3, 4
ENC_Q = 3
SC_MEAN = 8                 # 1: a sensor faster than the controller gives the mean of its
#                             samples since the last tick; 0: the latest (Sensor.readout)
SC_NOISY = 9                # 1: some robot's sensor has noise (its normals are computed)
SC_WIDTH = 10
# each kind's first measurement (M_*) and how many it produces
SENSOR_FIRST_KEY = (M_ACCEL_FORWARD, M_GYRO_PITCH, M_TILT, M_WHEEL_LEFT)
SENSOR_N_KEYS = (2, 2, 1, 2)
# per-robot sensor settings SR (SR_WIDTH, N): robot i's in column SR[:, i]
SR_ACC_STD, SR_GYRO_STD, SR_TILT_STD, SR_ENC_R, SR_ENC_L, SR_G, SR_ALPHA = range(7)
SR_WIDTH = 7
# per-robot sensor state SS (SS_WIDTH, N): robot i's in column SS[:, i]
SS_NEXT_DUE = 0                    # 4 entries, one per kind
SS_GYRO_BIAS = 4                   # 2
SS_GYRO_STARTED = 6
SS_GYRO_LP = 7                     # 2 low-pass blocks of 4 (y, previous input, time, primed)
SS_TILT_LP = 15                    # 1 block of 4
SS_SUM = 19                        # N_MEAS: sums of the samples since the last tick
SS_COUNT = 26                      # 4: their number, per kind (readout "mean")
SS_WIDTH = 30

# ----------------------------------------------------------------------------- estimators
# config row EC
EC_DT, EC_TILT_FROM_ACCEL, EC_FILTER, EC_A, EC_P0_ANGLE, EC_P0_BIAS, EC_Q_ANGLE, EC_Q_BIAS, \
    EC_R_ANGLE, EC_YAW_GYRO, EC_ODOMETRY, EC_R, EC_L, EC_BETA = range(14)
EC_WIDTH = 14
# per-robot state ES (tilt family; the observer uses dx (6) then primed)
ES_PRIMED, ES_PHI, ES_BIAS, ES_P00, ES_P01, ES_P10, ES_P11, ES_V, ES_YAWRATE, ES_PREV_MEAN, \
    ES_PREV_PSI = range(11)
ES_WIDTH = 11
# observer output codes: the state index measured
OUT_X, OUT_PSI, OUT_PSI_DOT, OUT_PHI, OUT_PHI_DOT = X, PSI, PSI_DOT, PHI, PHI_DOT

# ----------------------------------------------------------------------------- references
# reference kinds (ints[2]): constant, ramp r0 + r1 t, a table evaluated by the caller,
# the pure-pursuit course follower (twipkit.sim.course.CourseFollower)
REF_CONST, REF_RAMP, REF_TABLE, REF_COURSE = 0, 1, 2, 3
# the course table CW (legs + 1, CW_WIDTH): row j the vertex j, the arc length at which
# leg j starts, its length and speed (the last row: the end vertex, the course's length,
# 0, 0)
CW_X, CW_Y, CW_START, CW_LEN, CW_SPEED = range(5)
CW_WIDTH = 5
# the follower's config row CP
CP_LOOP, CP_LOOKAHEAD, CP_WINDOW, CP_LENGTH, CP_BRAKE_TIME, CP_DONE = range(6)
CP_WIDTH = 6
# per-robot follower state CS: the arc length along the course, m (laps add)
CS_PROGRESS = 0
CS_WIDTH = 1
