/* The co-simulation loop of spacecapture.simulate in C: step, sample, hold, log, check.
 *
 * The same loop as the Python one in simulate.py (the reference, and the fallback where no compiler is
 * found), step for step: a log row is [time, qpos, qvel] before the step | the command applied and the
 * command wanted | the sensors (read after the step that starts at the sample: the engine computes them
 * at the sample's state) | the controller's declared channels. MuJoCo is called through the function
 * pointers handed in (the library the Python bindings loaded), so nothing is linked; only the headers of
 * that MuJoCo version are compiled in.
 *
 * The control law, when there is one in C, is called at every control sample with the chaser's
 * coordinates and rates and the target's twist relative to the base:
 *     law(q, qd, rel, p, cp, mem, out), out = [command (n_act), declared channels (n_extra)].
 * Without one the command in qfrc_applied (and its wanted copy) is held as Python set it.
 */
#include <math.h>
#include <string.h>

#include <mujoco/mujoco.h>

typedef void (*law_fn)(const double *, const double *, const double *, const double *, const double *,
                       double *, double *);
typedef void (*engine_fn)(const mjModel *, mjData *);
typedef void (*state_fn)(const mjModel *, const mjData *, mjtNum *, int);

/* Mirrored by stepper.py's _Loop; keep the two in the same order. */
typedef struct {
    const mjModel *m;
    mjData *d;
    engine_fn do_step, do_forward;
    state_fn do_get_state;
    law_fn law; /* NULL: the command is held as set from Python */
    const double *law_p, *law_cp;
    double *law_mem, *law_out;
    double *log;    /* (rows, width) */
    double *wanted; /* (n_act,) the command as wanted */
    double *extra;  /* (n_extra,) the declared channels of the held sample */
    const double *joint_limit; /* (n_act - 3,) or NULL */
    double base_force, base_torque; /* < 0: unlimited */
    double max_penetration, energy_limit;
    long long n_steps, step, row, bad;
    int spec, n, n_act, target, k_ctrl, k_log, check_every;
    int c_cmd, c_want, c_sens, c_extra, width, n_extra;
    int i_kin, i_pot, i_dist;
} Loop;

enum { RUNNING = 0, COMPLETED = 1, BAD_COMMAND = 2, BAD_ACCELERATION = 3, BAD_ROW = 4, MONITOR = 5 };

static int finite_all(const double *x, long long count) {
    for (long long i = 0; i < count; ++i)
        if (!isfinite(x[i])) return 0;
    return 1;
}

/* The control law's command at this sample, within the actuator limits (ActuatorLimits.saturate). */
static int sample(Loop *L) {
    const mjData *d = L->d;
    double rel[3];
    for (int i = 0; i < 3; ++i) rel[i] = d->qvel[L->target + i] - d->qvel[i];
    L->law(d->qpos, d->qvel, rel, L->law_p, L->law_cp, L->law_mem, L->law_out);
    memcpy(L->wanted, L->law_out, sizeof(double) * L->n_act);
    if (!finite_all(L->wanted, L->n_act)) return BAD_COMMAND;
    double *applied = L->d->qfrc_applied;
    memcpy(applied, L->wanted, sizeof(double) * L->n_act);
    if (L->base_force >= 0) {
        const double magnitude = sqrt(applied[0] * applied[0] + applied[1] * applied[1]);
        if (magnitude > L->base_force) {
            const double scale = L->base_force / magnitude;
            applied[0] *= scale;
            applied[1] *= scale;
        }
    }
    if (L->base_torque >= 0) applied[2] = fmin(fmax(applied[2], -L->base_torque), L->base_torque);
    if (L->joint_limit)
        for (int k = 3; k < L->n_act; ++k)
            applied[k] = fmin(fmax(applied[k], -L->joint_limit[k - 3]), L->joint_limit[k - 3]);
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

/* Advance the loop through the steps before `stop` (at most the final state, step n_steps). */
int advance(Loop *L, long long stop) {
    const mjModel *m = L->m;
    mjData *d = L->d;
    const int nsens = m->nsensordata;
    if (stop > L->n_steps + 1) stop = L->n_steps + 1;
    while (L->step < stop) {
        const long long s = L->step;
        const int logging = s % L->k_log == 0;
        double *rec = L->log + L->row * L->width;
        if (logging) L->do_get_state(m, d, rec, L->spec);
        if (s < L->n_steps) {
            if (s % L->k_ctrl == 0) {
                /* the law's command, or the one set from Python: either ends the run if not finite */
                const int code = L->law ? sample(L) : finite_all(L->wanted, L->n_act) ? RUNNING : BAD_COMMAND;
                if (code != RUNNING) {
                    L->bad = L->row;
                    return code;
                }
            }
            L->do_step(m, d);
            if (d->warning[mjWARN_BADQACC].number) return BAD_ACCELERATION;
        } else {
            L->do_forward(m, d); /* the sensors of the final state */
        }
        L->step = s + 1;
        if (!logging) continue;
        memcpy(rec + L->c_cmd, d->qfrc_applied, sizeof(double) * L->n_act);
        memcpy(rec + L->c_want, L->wanted, sizeof(double) * L->n_act);
        memcpy(rec + L->c_sens, d->sensordata, sizeof(double) * nsens);
        memcpy(rec + L->c_extra, L->extra, sizeof(double) * L->n_extra);
        L->row += 1;
        if (L->row % L->check_every && s < L->n_steps) continue;
        const int code = check(L);
        if (code != RUNNING) return code;
    }
    return L->step > L->n_steps ? COMPLETED : RUNNING;
}

/* A law that replays a table of commands, one row of n_act = p[0] values per control sample (cp; mem[0]:
 * the next row): the loop's own cost on a given trajectory, for the benchmark and the tests. */
void replay_commands(const double *q, const double *qd, const double *rel, const double *p, const double *cp,
                     double *mem, double *out) {
    (void)q, (void)qd, (void)rel;
    const int n_act = (int)p[0];
    const long long row = (long long)mem[0];
    memcpy(out, cp + row * n_act, sizeof(double) * n_act);
    mem[0] = (double)(row + 1);
}
