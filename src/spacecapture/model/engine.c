/* The controllers' model of the chaser from MuJoCo's own functions, for the compiled law: the same
 * functions as the generated code of the symbolic chain (model/codegen.py) on the controller's own mjModel
 * and mjData (spacecapture/model/engine.py, EngineDynamics, is the readable reference and the Python path).
 *
 * p: the bytes of an Engine (the model, its data, the MuJoCo functions and the contact face's site), filled
 * by engine_bind and copied out with memcpy at each call (a double buffer is no Engine to the compiler).
 * ``at`` records the positions its stages were computed at (``done``: [stages, q]); a call at the same
 * positions skips what is done (the law's ee_pose after terms_jg at one q), with the same numbers.
 * The engine is reached through the addresses of the library the Python bindings loaded, as plant/stepper.c
 * does: nothing is linked. @n@ is the chain's number of coordinates (nv of the chaser's model); @nq@ and
 * @nv@ its positions and rates, both @n@ in the plane. The spatial law (control/spatial_capture.c) is
 * compiled after this file with its own @nq@ = 7 + N + 3 (a free base's quaternion) and @n@ = @nv@ =
 * 6 + N + 3; it calls at() and the Engine's functions, not the planar ones below (ee_pose, ...).
 */
#include <math.h>
#include <string.h>

#include <mujoco/mujoco.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

typedef void (*Stage)(const mjModel *, mjData *);
typedef struct {
    const mjModel *m;
    mjData *d;
    Stage kinematics, com_pos, make_m, com_vel;
    void (*full_m)(const mjModel *, const mjData *, mjtNum *);
    void (*rne)(const mjModel *, mjData *, int, mjtNum *);
    void (*jac_site)(const mjModel *, const mjData *, mjtNum *, mjtNum *, int);
    long long site;
    double *done; /* [0 none, 1 kinematics, 2 and com_pos; the positions they are of (n)] */
} Engine;

/* the number of doubles an Engine takes in p */
long long engine_doubles(void) { return (long long)((sizeof(Engine) + sizeof(double) - 1) / sizeof(double)); }

/* fns: kinematics, com_pos, make_m, com_vel, full_m, rne, jac_site (their addresses, in this order) */
void engine_bind(double *p, const mjModel *m, mjData *d, void *const *fns, long long site, double *done) {
    Engine e;
    e.m = m;
    e.d = d;
    e.kinematics = (Stage)fns[0];
    e.com_pos = (Stage)fns[1];
    e.make_m = (Stage)fns[2];
    e.com_vel = (Stage)fns[3];
    e.full_m = (void (*)(const mjModel *, const mjData *, mjtNum *))fns[4];
    e.rne = (void (*)(const mjModel *, mjData *, int, mjtNum *))fns[5];
    e.jac_site = (void (*)(const mjModel *, const mjData *, mjtNum *, mjtNum *, int))fns[6];
    e.site = site;
    e.done = done;
    done[0] = 0.0;
    memcpy(p, &e, sizeof e);
}

/* the positions set and the kinematics (and, with com, the inertias and motion axes at the centre of mass),
 * unless they are done at these positions already */
static Engine at(const double *q, const double *p, int com) {
    Engine e;
    memcpy(&e, p, sizeof e);
    double *done = e.done;
    const int same = done[0] > 0 && memcmp(done + 1, q, sizeof(double) * @nq@) == 0;
    if (!same) {
        memcpy(e.d->qpos, q, sizeof(double) * @nq@);
        e.kinematics(e.m, e.d);
        memcpy(done + 1, q, sizeof(double) * @nq@);
        done[0] = 1.0;
    }
    if (com && done[0] < 2) {
        e.com_pos(e.m, e.d);
        done[0] = 2.0;
    }
    return e;
}

/* the contact face's centre and its angle, on the branch of the summed hinge angles (the symbolic one) */
static void face_pose(const Engine *e, const double *q, double *pose) {
    const mjtNum *x = e->d->site_xpos + 3 * e->site, *R = e->d->site_xmat + 9 * e->site;
    double turned = q[2] + q[@n@ - 1];
    for (int k = 3; k < @n@ - 2; ++k) turned += q[k];
    pose[0] = x[0];
    pose[1] = x[1];
    pose[2] = turned + remainder(atan2(R[3], R[0]) - turned, 2 * M_PI);
}

void mass_matrix(const double *restrict q, const double *restrict p, double *restrict out_H) {
    Engine e = at(q, p, 1);
    e.make_m(e.m, e.d);
    e.full_m(e.m, e.d, out_H);
}

void bias(const double *restrict q, const double *restrict qd, const double *restrict p,
          double *restrict out_C) {
    Engine e = at(q, p, 1);
    memcpy(e.d->qvel, qd, sizeof(double) * @nv@);
    e.com_vel(e.m, e.d);
    e.rne(e.m, e.d, 0, out_C); /* no gravity (zero in the scene); the springs are qfrc_passive, not here */
}

void ee_pose(const double *restrict q, const double *restrict p, double *restrict out_ee) {
    Engine e = at(q, p, 0);
    face_pose(&e, q, out_ee);
}

/* rows x, y of the site's translation Jacobian and z of its rotation Jacobian */
static void face_jacobian(const Engine *e, double *J) {
    mjtNum jacp[3 * @n@], jacr[3 * @n@];
    e->jac_site(e->m, e->d, jacp, jacr, (int)e->site);
    memcpy(J, jacp, sizeof(double) * 2 * @n@);
    memcpy(J + 2 * @n@, jacr + 2 * @n@, sizeof(double) * @n@);
}

void ee_jacobian(const double *restrict q, const double *restrict p, double *restrict out_J) {
    Engine e = at(q, p, 1);
    face_jacobian(&e, out_J);
}

/* [px, py, L about the world origin] = A qd: the base rows of H are the linear momentum and the angular
 * momentum about the base's centre of mass; L_O = L_b + x0 py - y0 px */
void momentum_matrix(const double *restrict q, const double *restrict p, double *restrict out_A) {
    double H[@n@ * @n@];
    mass_matrix(q, p, H);
    for (int c = 0; c < @n@; ++c) {
        out_A[c] = H[c];
        out_A[@n@ + c] = H[@n@ + c];
        out_A[2 * @n@ + c] = H[2 * @n@ + c] + q[0] * H[@n@ + c] - q[1] * H[c];
    }
}

void terms(const double *restrict q, const double *restrict qd, const double *restrict p,
           double *restrict out_H, double *restrict out_C, double *restrict out_J) {
    Engine e = at(q, p, 1);
    e.make_m(e.m, e.d);
    e.full_m(e.m, e.d, out_H);
    face_jacobian(&e, out_J);
    memcpy(e.d->qvel, qd, sizeof(double) * @nv@);
    e.com_vel(e.m, e.d);
    e.rne(e.m, e.d, 0, out_C);
}
