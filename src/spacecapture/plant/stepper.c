/* The co-simulation loop of spacecapture.simulate in C: step, sample, hold, log, check.
 *
 * The same loop as the Python one in simulate.py (the reference, and the fallback where no compiler is
 * found), step for step: a log row is [time, qpos, qvel] before the step | the command applied and the
 * command wanted | the sensors (read after the step that starts at the sample: the engine computes them
 * at the sample's state) | what the controller was given (with delay or noise) | the controller's declared
 * channels. MuJoCo is called through the function pointers handed in (the library the Python bindings
 * loaded), so nothing is linked; only the headers of that MuJoCo version are compiled in.
 *
 * The control law, when there is one in C, is called at every control sample with the chaser's
 * coordinates and rates and the target's pose and twist relative to the base (rel, 6 values), as the
 * controller is given them:
 *     law(q, qd, rel, p, cp, mem, out), out = [command (n_act), declared channels (n_extra)].
 * Without one the command in qfrc_applied (and its wanted copy) is held as Python set it. A spatial
 * run's sensing (spatial set) delivers the spatial fields instead (spatial_measure, as
 * spatial_sensing.py's SpatialSensor): the law is called with the chaser's coordinates as delivered and
 * the delivered relative twist as rel.
 *
 * The structure Loop, its field offsets and the return codes are exported (loop_fields, loop_offsets,
 * loop_codes) and checked by stepper.py when it loads this library: nothing is mirrored by hand.
 */
#include <math.h>
#include <setjmp.h>
#include <stddef.h>
#include <string.h>

#include <mujoco/mujoco.h>

typedef void (*law_fn)(const double *, const double *, const double *, const double *, const double *,
                       double *, double *);
typedef void (*engine_fn)(const mjModel *, mjData *);
typedef void (*state_fn)(const mjModel *, const mjData *, mjtNum *, int);
typedef void (*error_fn)(const char *);
typedef void (*quat2_fn)(mjtNum *, const mjtNum *, const mjtNum *); /* mju_mulQuat, mju_rotVecQuat */
typedef void (*quat1_fn)(mjtNum *, const mjtNum *);                 /* mju_negQuat */
typedef void (*axis_fn)(mjtNum *, const mjtNum *, mjtNum);          /* mju_axisAngle2Quat */

/* X(type, name, kind): kind P a pointer, D a double, L a long long, I an int (for stepper.py). */
#define LOOP_FIELDS(X)                                                                                   \
    X(const mjModel *, m, P)                                                                              \
    X(mjData *, d, P)                                                                                     \
    X(engine_fn, do_step, P)                                                                              \
    X(engine_fn, do_forward, P)                                                                           \
    X(state_fn, do_get_state, P)                                                                          \
    X(law_fn, law, P)              /* NULL: the command is held as set from Python */                     \
    X(const double *, law_p, P)                                                                           \
    X(const double *, law_cp, P)                                                                          \
    X(double *, law_mem, P)                                                                               \
    X(double *, law_out, P)                                                                               \
    X(double *, log, P)            /* (rows, width) */                                                    \
    X(double *, wanted, P)         /* (n_act,) the command as wanted */                                   \
    X(double *, extra, P)          /* (n_extra,) the declared channels of the held sample */              \
    X(const double *, joint_limit, P) /* (n_act - n_base,) or NULL */                                     \
    X(const double *, base_box, P) /* (6,) the spatial base's bounds per its axes (F, T), or NULL */      \
    X(double *, ring, P)           /* (ring_len, 2 nq): the last states, for the delay */                 \
    X(const double *, noise, P)    /* (samples, 2 nq): the noise of each control sample */                \
    X(const long long *, source, P) /* (samples, 2 nq): the step each value was taken at, or NULL */      \
    X(error_fn *, error_hook, P)   /* &mju_user_error of that library, or NULL */                         \
    X(double *, measured, P)       /* (2 nq,) what the controller is given at the held sample */          \
    X(double, base_force, D)       /* < 0: unlimited */                                                   \
    X(double, base_torque, D)                                                                             \
    X(double, max_penetration, D)                                                                         \
    X(double, energy_limit, D)                                                                            \
    X(long long, n_steps, L)                                                                              \
    X(long long, step, L)                                                                                 \
    X(long long, row, L)                                                                                  \
    X(long long, bad, L)                                                                                  \
    X(int, spec, I)                                                                                       \
    X(int, n, I)                                                                                          \
    X(int, n_act, I)                                                                                      \
    X(int, n_base, I)              /* the base's actuated rows: 3 in the plane, 6 in 3-D */               \
    X(int, nq, I)                                                                                         \
    X(int, target, I)                                                                                     \
    X(int, k_ctrl, I)                                                                                     \
    X(int, k_log, I)                                                                                      \
    X(int, check_every, I)                                                                                \
    X(int, c_cmd, I)                                                                                      \
    X(int, c_want, I)                                                                                     \
    X(int, c_sens, I)                                                                                     \
    X(int, c_meas, I)                                                                                     \
    X(int, c_extra, I)                                                                                    \
    X(int, width, I)                                                                                      \
    X(int, n_extra, I)                                                                                    \
    X(int, i_kin, I)                                                                                      \
    X(int, i_pot, I)                                                                                      \
    X(int, i_dist, I)                                                                                     \
    X(int, sensing, I)             /* 1: the controller is given `measured`, not the state */             \
    X(int, delay, I)               /* physics steps of age of the measurement (source NULL) */            \
    X(int, ring_len, I)            /* states kept in ring: step s in ring[s % ring_len] */              \
    X(int, nv, I)                  /* the state's rates (a ring row: nq + nv; nq in the plane) */       \
    X(int, n_meas, I)              /* the values of measured logged (2 nq in the plane) */              \
    X(int, spatial, I)             /* 1: the spatial fields delivered (spatial_measure) */               \
    X(int, n_cols, I)              /* the columns of noise and source (the spatial plan's 2 (15 + N)) */ \
    X(double *, given, P)          /* (nq + nv,) the spatial law's qpos, qvel as delivered */           \
    X(quat2_fn, mul_quat, P)       /* MuJoCo's own quaternion functions (the Python sensor's) */        \
    X(quat2_fn, rot_vec_quat, P)                                                                          \
    X(quat1_fn, neg_quat, P)                                                                              \
    X(axis_fn, axis_angle_quat, P)

#define DECLARE(type, name, kind) type name;
typedef struct {
    LOOP_FIELDS(DECLARE)
} Loop;

/* How advance ends; stepper.py's Code, and simulate.py's table of each end's status and message. The
 * last is never returned here: a controller called from Python that raised (simulate.py's Run.sample). */
#define CODES(X)                                                                                         \
    X(RUNNING) X(COMPLETED) X(BAD_COMMAND) X(ENGINE_WARNING) X(BAD_ROW) X(MONITOR) X(ENGINE_ERROR)        \
    X(CONTROLLER_ERROR)
#define ENUM(name) name,
enum { CODES(ENUM) N_CODES };

/* "name:kind,..." of the fields of Loop, in order. */
const char *loop_fields(void) {
#define NAME(type, name, kind) #name ":" #kind ","
    return LOOP_FIELDS(NAME);
#undef NAME
}

/* The offset of each field of Loop in out (in order); returns sizeof(Loop). */
long long loop_offsets(long long *out) {
    int i = 0;
#define OFFSET(type, name, kind) out[i++] = (long long)offsetof(Loop, name);
    LOOP_FIELDS(OFFSET)
#undef OFFSET
    return (long long)sizeof(Loop);
}

/* "NAME,..." of the return codes of advance, in the order of their values. */
const char *loop_codes(void) {
#define CODE(name) #name ","
    return CODES(CODE);
#undef CODE
}

static int finite_all(const double *x, long long count) {
    for (long long i = 0; i < count; ++i)
        if (!isfinite(x[i])) return 0;
    return 1;
}

/* Whether the loop keeps past states (sensing.py's SensingPlan.stores). */
static int stores(const Loop *L) { return L->source != NULL || L->delay > 0; }

/* The state of this step into the ring of past states. */
static void store(Loop *L) {
    double *slot = L->ring + (L->step % L->ring_len) * (L->nq + L->nv);
    memcpy(slot, L->d->qpos, sizeof(double) * L->nq);
    memcpy(slot + L->nq, L->d->qvel, sizeof(double) * L->nv);
}

/* With a source table: each coordinate's value taken at its own step, plus its error; the target's
 * coordinates relative to the base's measured ones (sensing.py's SensingPlan.measured). */
static void measure_timed(Loop *L, long long sample) {
    const int size = 2 * L->nq;
    const long long *src = L->source + sample * size;
    const double *noise = L->noise + sample * size;
    for (int i = 0; i < size; ++i) L->measured[i] = L->ring[(src[i] % L->ring_len) * size + i] + noise[i];
    for (int half = 0; half < size; half += L->nq)
        for (int i = 0; i < 3; ++i) {
            const int t = half + L->target + i, b = half + i;
            L->measured[t] += L->measured[b] - L->ring[(src[t] % L->ring_len) * size + b];
        }
}

/* What the controller is given at this step: the state delay steps old plus this sample's noise. */
static void measure(Loop *L) {
    const int size = 2 * L->nq;
    const long long s = L->step, back = s > L->delay ? s - L->delay : 0;
    const double *noise = L->noise + (s / L->k_ctrl) * size;
    if (L->source) {
        measure_timed(L, s / L->k_ctrl);
    } else if (L->delay) {
        const double *slot = L->ring + (back % L->ring_len) * size;
        for (int i = 0; i < size; ++i) L->measured[i] = slot[i] + noise[i];
    } else {
        for (int i = 0; i < L->nq; ++i) L->measured[i] = L->d->qpos[i] + noise[i];
        for (int i = 0; i < L->nq; ++i) L->measured[L->nq + i] = L->d->qvel[i] + noise[L->nq + i];
    }
}

/* The spatial state a field was taken at for this sample (SpatialSensor._taken): its source step's, else
 * the state delay steps old, else this step's (stored by spatial_measure). */
static const double *spatial_taken(const Loop *L, int column) {
    const long long s = L->step, sample = s / L->k_ctrl;
    const long long at = L->source ? L->source[sample * L->n_cols + column] : s > L->delay ? s - L->delay : 0;
    return L->ring + (at % L->ring_len) * (L->nq + L->nv);
}

/* A pose's attitude turned by the rotation vector v in its own axes (control/spatial.py's quat_turned) */
static void spatial_turned(const Loop *L, const double *quat, const double *v, double *out) {
    const double angle = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (angle == 0) {
        memcpy(out, quat, sizeof(double) * 4);
        return;
    }
    const double axis[3] = {v[0] / angle, v[1] / angle, v[2] / angle};
    double turn[4];
    L->axis_angle_quat(turn, axis, angle);
    L->mul_quat(out, quat, turn);
}

/* What the spatial law is given at this sample (spatial_sensing.py's SpatialSensor.fields and deliver):
 * measured, the fields as delivered (the base's pose (7) and twist (6), the joints' angles and rates, the
 * springs' offsets and rates (3 each), the target's pose (7) and twist (6) relative to the base), each
 * taken at its own step with its error; given, the chaser's coordinates as delivered (the target's left as
 * they are: the law takes the delivered relative twist, the last six of measured). */
static void spatial_measure(Loop *L) {
    const int nq = L->nq, N = L->n_act - 6, half = L->n_cols / 2, tq = 10 + N, tv = nq + 9 + N;
    const double *noise = L->noise + (L->step / L->k_ctrl) * L->n_cols;
    double *out = L->measured;
    if (!stores(L)) store(L); /* every value taken now: this step's state, ring_len 1 */
    /* the chaser's fields, in order: (first error column, where in [qpos, qvel], count) */
    const int fields[6][3] = {{0, 0, 7},           {half, nq, 6},         {6, 7, N},
                              {half + 6, nq + 6, N}, {6 + N, 7 + N, 3},   {half + 6 + N, nq + 6 + N, 3}};
    int at = 0;
    for (int f = 0; f < 6; ++f) {
        const double *taken = spatial_taken(L, fields[f][0]) + fields[f][1], *e = noise + fields[f][0];
        if (f == 0) { /* the base's pose: its position plus the error, its attitude turned by it */
            for (int i = 0; i < 3; ++i) out[i] = taken[i] + e[i];
            spatial_turned(L, taken + 3, e + 3, out + 3);
        } else {
            for (int i = 0; i < fields[f][2]; ++i) out[at + i] = taken[i] + e[i];
        }
        at += fields[f][2];
    }
    { /* the target's pose relative to the base (relative_pose), then its error */
        const double *taken = spatial_taken(L, 9 + N), *e = noise + 9 + N;
        double conjugate[4], attitude[4];
        L->neg_quat(conjugate, taken + 3);
        L->mul_quat(attitude, conjugate, taken + tq + 3);
        for (int i = 0; i < 3; ++i) out[at + i] = taken[tq + i] - taken[i] + e[i];
        spatial_turned(L, attitude, e + 3, out + at + 3);
        at += 7;
    }
    { /* the target's twist relative to the base, world axes (relative_twist), plus its error */
        const double *taken = spatial_taken(L, half + 9 + N), *e = noise + half + 9 + N;
        double target[3], base[3];
        L->rot_vec_quat(target, taken + tv + 3, taken + tq + 3);
        L->rot_vec_quat(base, taken + nq + 3, taken + 3);
        for (int i = 0; i < 3; ++i) {
            out[at + i] = taken[tv + i] - taken[nq + i] + e[i];
            out[at + 3 + i] = target[i] - base[i] + e[3 + i];
        }
    }
    /* the chaser's coordinates as delivered, in the law's qpos and qvel */
    double *qpos = L->given, *qvel = L->given + nq;
    memcpy(qpos, out, sizeof(double) * 7);
    memcpy(qvel, out + 7, sizeof(double) * 6);
    memcpy(qpos + 7, out + 13, sizeof(double) * N);
    memcpy(qvel + 6, out + 13 + N, sizeof(double) * N);
    memcpy(qpos + 7 + N, out + 13 + 2 * N, sizeof(double) * 3);
    memcpy(qvel + 6 + N, out + 16 + 2 * N, sizeof(double) * 3);
}

/* For a controller in Python: what it is given at the current step (a sample). */
void sense(Loop *L) {
    if (stores(L)) store(L);
    measure(L);
}

/* The spatial base's wrench within the box of its axes (SpatialActuatorLimits.saturate): the force (world
 * axes) turned into the base's axes by its attitude (mju_quat2Mat's arithmetic) and clipped there where a
 * component is beyond its bound, the torque (the base's axes) clipped; a bound < 0: unlimited. */
static void box_clip(const Loop *L, double *u) {
    const double *q = L->d->qpos + 3, *F = L->base_box, *T = L->base_box + 3;
    const double q00 = q[0] * q[0], q01 = q[0] * q[1], q02 = q[0] * q[2], q03 = q[0] * q[3];
    const double q11 = q[1] * q[1], q12 = q[1] * q[2], q13 = q[1] * q[3], q22 = q[2] * q[2];
    const double q23 = q[2] * q[3], q33 = q[3] * q[3];
    const double R[9] = {q00 + q11 - q22 - q33, 2 * (q12 - q03), 2 * (q13 + q02),
                         2 * (q12 + q03), q00 - q11 + q22 - q33, 2 * (q23 - q01),
                         2 * (q13 - q02), 2 * (q23 + q01), q00 - q11 - q22 + q33};
    double local[3];
    int beyond = 0;
    for (int i = 0; i < 3; ++i) {
        local[i] = R[i] * u[0] + R[3 + i] * u[1] + R[6 + i] * u[2];
        beyond |= F[i] >= 0 && fabs(local[i]) > F[i];
    }
    if (beyond) {
        for (int i = 0; i < 3; ++i)
            if (F[i] >= 0) local[i] = fmin(fmax(local[i], -F[i]), F[i]);
        for (int r = 0; r < 3; ++r) u[r] = R[3 * r] * local[0] + R[3 * r + 1] * local[1] + R[3 * r + 2] * local[2];
    }
    for (int i = 0; i < 3; ++i)
        if (T[i] >= 0) u[3 + i] = fmin(fmax(u[3 + i], -T[i]), T[i]);
}

/* The control law's command at this sample, within the actuator limits (ActuatorLimits.saturate; in 3-D
 * box_clip). */
static int sample(Loop *L) {
    const mjData *d = L->d;
    if (L->spatial) {
        spatial_measure(L); /* the spatial law takes the delivered relative twist */
        L->law(L->given, L->given + L->nq, L->measured + L->n_meas - 6, L->law_p, L->law_cp, L->law_mem,
               L->law_out);
    } else {
        if (L->sensing) measure(L);
        const double *pos = L->sensing ? L->measured : d->qpos;
        const double *vel = L->sensing ? L->measured + L->nq : d->qvel;
        double rel[6]; /* the target's pose and twist relative to the base */
        for (int i = 0; i < 3; ++i) rel[i] = pos[L->target + i] - pos[i];
        for (int i = 0; i < 3; ++i) rel[3 + i] = vel[L->target + i] - vel[i];
        L->law(pos, vel, rel, L->law_p, L->law_cp, L->law_mem, L->law_out);
    }
    memcpy(L->wanted, L->law_out, sizeof(double) * L->n_act);
    if (!finite_all(L->wanted, L->n_act)) return BAD_COMMAND;
    double *applied = L->d->qfrc_applied;
    memcpy(applied, L->wanted, sizeof(double) * L->n_act);
    if (L->base_box) box_clip(L, applied);
    if (L->base_force >= 0) {
        const double magnitude = sqrt(applied[0] * applied[0] + applied[1] * applied[1]);
        if (magnitude > L->base_force) {
            const double scale = L->base_force / magnitude;
            applied[0] *= scale;
            applied[1] *= scale;
        }
    }
    if (L->base_torque >= 0) applied[2] = fmin(fmax(applied[2], -L->base_torque), L->base_torque);
    const int nb = L->n_base;
    if (L->joint_limit)
        for (int k = nb; k < L->n_act; ++k)
            applied[k] = fmin(fmax(applied[k], -L->joint_limit[k - nb]), L->joint_limit[k - nb]);
    return RUNNING;
}

/* The checks of every check_every-th row (and the last): a non-finite value in the rows since the last
 * check (L->bad is the first such row), then the divergence monitor's bounds on the newest row. */
static int check(Loop *L) {
    const long long first = L->row > L->check_every ? L->row - L->check_every : 0;
    for (long long r = first; r < L->row; ++r)
        if (!finite_all(L->log + r * L->width, L->width)) {
            L->bad = r;
            return BAD_ROW;
        }
    const double *rec = L->log + (L->row - 1) * L->width;
    const double energy = rec[L->i_kin] + rec[L->i_pot];
    if (!isfinite(energy) || -rec[L->i_dist] > L->max_penetration || energy > L->energy_limit) {
        L->bad = L->row;
        return MONITOR;
    }
    return RUNNING;
}

/* The rest of a logged row, after the step: command applied and wanted, sensors, measured, channels. */
static void finish_row(Loop *L, double *rec) {
    memcpy(rec + L->c_cmd, L->d->qfrc_applied, sizeof(double) * L->n_act);
    memcpy(rec + L->c_want, L->wanted, sizeof(double) * L->n_act);
    memcpy(rec + L->c_sens, L->d->sensordata, sizeof(double) * L->m->nsensordata);
    if (L->sensing) memcpy(rec + L->c_meas, L->measured, sizeof(double) * L->n_meas);
    memcpy(rec + L->c_extra, L->extra, sizeof(double) * L->n_extra);
}

/* MuJoCo's errors during advance: its error handler (mju_user_error) is ours for the call, and jumps back
 * to advance with the message, which loop_error returns; the process lives, the rows logged are kept.
 * The jump and the message are per thread; an error on another thread goes to the handler we replaced. */
static _Thread_local jmp_buf *error_jump;
static _Thread_local char error_message[1024];
static error_fn replaced;

static void on_error(const char *message) {
    if (!error_jump) {
        if (replaced) replaced(message);
        return;
    }
    strncpy(error_message, message, sizeof(error_message) - 1);
    error_message[sizeof(error_message) - 1] = 0;
    longjmp(*error_jump, 1);
}

const char *loop_error(void) { return error_message; }

static int steps(Loop *L, long long stop);

/* Advance the loop through the steps before `stop` (at most the final state, step n_steps). */
int advance(Loop *L, long long stop) {
    if (!L->error_hook) return steps(L, stop);
    jmp_buf jump;
    error_fn previous = *L->error_hook;
    if (previous != on_error) replaced = previous;
    *L->error_hook = on_error;
    error_jump = &jump;
    error_message[0] = 0;
    int code;
    if (setjmp(jump)) {
        code = ENGINE_ERROR;
    } else {
        code = steps(L, stop);
    }
    error_jump = NULL;
    *L->error_hook = previous;
    return code;
}

static int steps(Loop *L, long long stop) {
    const mjModel *m = L->m;
    mjData *d = L->d;
    if (stop > L->n_steps + 1) stop = L->n_steps + 1;
    while (L->step < stop) {
        const long long s = L->step;
        const int logging = s % L->k_log == 0;
        double *rec = L->log + L->row * L->width;
        if (logging) L->do_get_state(m, d, rec, L->spec);
        if (s < L->n_steps) {
            if (stores(L)) store(L);
            if (s % L->k_ctrl == 0) {
                /* the law's command, or the one set from Python: either ends the run if not finite */
                const int code = L->law ? sample(L) : finite_all(L->wanted, L->n_act) ? RUNNING : BAD_COMMAND;
                if (code != RUNNING) {
                    L->bad = L->row;
                    return code;
                }
            }
            L->do_step(m, d);
            /* the warnings after which MuJoCo resets the state: the run ends before it is logged */
            if (d->warning[mjWARN_BADQACC].number || d->warning[mjWARN_BADQVEL].number ||
                d->warning[mjWARN_BADQPOS].number)
                return ENGINE_WARNING;
        } else {
            L->do_forward(m, d); /* the sensors of the final state */
        }
        L->step = s + 1;
        if (!logging) continue;
        finish_row(L, rec);
        L->row += 1;
        if (L->row % L->check_every && s < L->n_steps) continue;
        const int code = check(L);
        if (code != RUNNING) return code;
    }
    return L->step > L->n_steps ? COMPLETED : RUNNING;
}
