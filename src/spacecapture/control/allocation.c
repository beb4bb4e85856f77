/* The allocation of `allocated` in C: control/allocation.py is its readable reference, step for step.
 *
 * Self-contained (math.h only), so that tests/allocation_asan.c compiles it alone under AddressSanitizer;
 * the chain's code is built with it placed before impedance_capture.c, which calls allocate().
 *
 * Memory safety by construction: the active set of solve_qp never holds more than n constraints (a
 * normal dependent on the active ones never joins, and at q = n every normal is), every index is within
 * [0, q) or [0, m), every factorization checks its pivots, and every loop has a bound.
 */
#include <math.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* solve_qp's outcomes (allocation.py: OPTIMAL, INFEASIBLE, FAILED) */
enum { QP_OPTIMAL = 0, QP_INFEASIBLE = 1, QP_FAILED = 2 };
/* allocate's levels (allocation.py: MET, RELAXED, FALLBACK) */
enum { ALLOC_MET = 0, ALLOC_RELAXED = 1, ALLOC_FALLBACK = 2 };
#define QP_MAX_ITER 200
#define QP_FEASIBLE 1e-9   /* a constraint is met when its slack is above -this */
#define QP_DEPENDENT 1e-12 /* a normal is dependent on the active ones below this share of it */
#define QP_DEGENERATE 1e-8 /* a violated row dependent on the active ones is met above -this (rounding) */
#define ALLOC_FACES 16     /* faces of the polygon inside the base force's circle */
#define ALLOC_TOLERANCE 1e-6 /* the relaxed bound of Eq. 26: within this share of the least */
#define ALLOC_BISECTIONS 64   /* at most this many halvings of its bracket */

/* A <- its Cholesky factor L (lower triangle, row-major size x size), A symmetric positive definite.
 * Returns 0 (A left part-factored) when a pivot is not a positive finite number. */
static int cholesky_factor(int size, double *A) {
    for (int j = 0; j < size; ++j) {
        double d = A[j * size + j];
        for (int k = 0; k < j; ++k) d -= A[j * size + k] * A[j * size + k];
        if (!(d > 0.0) || !isfinite(d)) return 0;
        A[j * size + j] = sqrt(d);
        for (int i = j + 1; i < size; ++i) {
            double s = A[i * size + j];
            for (int k = 0; k < j; ++k) s -= A[i * size + k] * A[j * size + k];
            A[i * size + j] = s / A[j * size + j];
        }
    }
    return 1;
}

/* x <- (L L^T)^-1 x, L the factor cholesky_factor left in A. */
static void cholesky_substitute(int size, const double *A, double *x) {
    for (int i = 0; i < size; ++i) {
        for (int k = 0; k < i; ++k) x[i] -= A[i * size + k] * x[k];
        x[i] /= A[i * size + i];
    }
    for (int i = size - 1; i >= 0; --i) {
        for (int k = i + 1; k < size; ++k) x[i] -= A[k * size + i] * x[k];
        x[i] /= A[i * size + i];
    }
}

/* x <- A^-1 x for a symmetric positive definite A (overwritten by its factor); 0 if A is not. */
static int cholesky_solve(int size, double *A, double *x) {
    if (!cholesky_factor(size, A)) return 0;
    cholesky_substitute(size, A, x);
    return 1;
}

/* inv <- A^-1 (size x size) for a symmetric positive definite A (overwritten by its factor); 0 if not. */
static int cholesky_inverse(int size, double *A, double *inv) {
    if (!cholesky_factor(size, A)) return 0;
    for (int c = 0; c < size; ++c) {
        double e[size];
        for (int i = 0; i < size; ++i) e[i] = i == c ? 1.0 : 0.0;
        cholesky_substitute(size, A, e);
        for (int i = 0; i < size; ++i) inv[i * size + c] = e[i];
    }
    return 1;
}

static double dot(int size, const double *a, const double *b) {
    double s = 0.0;
    for (int i = 0; i < size; ++i) s += a[i] * b[i];
    return s;
}

static int finite_vector(int size, const double *x) {
    for (int i = 0; i < size; ++i)
        if (!isfinite(x[i])) return 0;
    return 1;
}

/* argmin 1/2 x'Qx + c'x subject to A x >= b (m rows), by Goldfarb and Idnani's dual active-set method:
 * allocation.py's solve_qp. Returns QP_OPTIMAL (x the solution), QP_INFEASIBLE (no x meets the rows) or
 * QP_FAILED (a factor not positive definite, a non-finite iterate, the iterations spent); x is then the
 * last iterate. Q is overwritten. */
static int solve_qp(int n, int m, double *Q, const double *c, const double *A, const double *b, double *x) {
    double Qi[n * n], QiA[n * n], u[n + 1], v[n], z[n], r[n], Mq[n * n];
    int active[n], q = 0; /* 0 <= q <= n: the rows active[0..q) have independent normals */
    if (!cholesky_inverse(n, Q, Qi)) return QP_FAILED;
    for (int i = 0; i < n; ++i) x[i] = -dot(n, Qi + i * n, c);
    for (int iter = 0; iter < QP_MAX_ITER; ++iter) {
        if (!finite_vector(n, x)) return QP_FAILED;
        int p = -1;
        double worst = INFINITY;
        for (int j = 0; j < m; ++j) { /* every slack finite, so 0 <= p < m once m > 0 */
            const double slack = dot(n, A + j * n, x) - b[j];
            if (!isfinite(slack)) return QP_FAILED;
            if (slack < worst) worst = slack, p = j;
        }
        if (p < 0 || worst >= -QP_FEASIBLE) return QP_OPTIMAL;
        u[q] = 0.0; /* the multiplier of p, after the active ones' */
        const double *np_ = A + p * n;
        for (;;) {
            for (int i = 0; i < n; ++i) v[i] = dot(n, Qi + i * n, np_);
            for (int j = 0; j < q; ++j)
                for (int i = 0; i < n; ++i) QiA[j * n + i] = dot(n, Qi + i * n, A + active[j] * n);
            for (int j = 0; j < q; ++j) {
                r[j] = dot(n, A + active[j] * n, v);
                for (int k = 0; k < q; ++k) Mq[j * q + k] = dot(n, A + active[j] * n, QiA + k * n);
            }
            if (q && !cholesky_solve(q, Mq, r)) return QP_FAILED;
            for (int i = 0; i < n; ++i) {
                z[i] = v[i];
                for (int j = 0; j < q; ++j) z[i] -= QiA[j * n + i] * r[j];
            }
            double t1 = INFINITY;
            int drop = -1;
            for (int j = 0; j < q; ++j)
                if (r[j] > 0 && u[j] / r[j] < t1) t1 = u[j] / r[j], drop = j;
            /* the primal step is zero when p's normal lies in the span of the active ones (relative test);
             * n independent normals span everything */
            const double zn = dot(n, z, np_), scale = dot(n, v, np_);
            const int independent = q < n && zn > QP_DEPENDENT * scale;
            const double t2 = independent ? -(dot(n, np_, x) - b[p]) / zn : INFINITY;
            const double t = fmin(t1, t2);
            if (isinf(t)) /* p depends on the active rows: infeasible, unless violated at rounding's level */
                return b[p] - dot(n, np_, x) <= QP_DEGENERATE ? QP_OPTIMAL : QP_INFEASIBLE;
            if (!isfinite(t)) return QP_FAILED;
            if (!isinf(t2))
                for (int i = 0; i < n; ++i) x[i] += t * z[i];
            for (int j = 0; j < q; ++j) u[j] -= t * r[j];
            u[q] += t;
            if (t == t2) { /* a full step: p joins the active set (q < n: independent) */
                active[q++] = p;
                break;
            }
            /* a partial step (0 <= drop < q: t1 is finite): that constraint leaves, p's multiplier moves down */
            for (int j = drop; j < q - 1; ++j) active[j] = active[j + 1];
            for (int j = drop; j < q; ++j) u[j] = u[j + 1];
            q -= 1;
        }
    }
    return QP_FAILED;
}

/* The rows of the actuator limits on u = M a + h (A a >= b, n columns). In the plane (rotation null): the
 * force polygon, the base torque, the joint torques (limits = [base force, base torque, joint torques
 * (n - 3)]); in 3-D (rotation: the base's attitude, row-major, its axes the columns): the box of the base's
 * axes, |e_i . u_force| <= F_i and |u_torque,i| <= T_i, then the joint torques (limits = [F (3), T (3),
 * joint torques (n - 6)]; allocation.py's _box_rows). A negative bound: unlimited. Returns the rows. */
static int actuator_rows(int n, const double *M, const double *h, const double *limits, const double *rotation,
                         double *A, double *b) {
    int m = 0;
#define BOUND(ROW, OFFSET, LIMIT)                                                                       \
    do {                                                                                                 \
        for (int i = 0; i < n; ++i) A[m * n + i] = -(ROW)[i], A[(m + 1) * n + i] = (ROW)[i];             \
        b[m] = (OFFSET) - (LIMIT), b[m + 1] = -(OFFSET) - (LIMIT);                                       \
        m += 2;                                                                                          \
    } while (0)
    const int base = rotation ? 6 : 3;
    if (rotation) {
        double row[n];
        /* the axes' index is j: BOUND's own loop runs over i */
        for (int j = 0; j < 3; ++j) {
            if (limits[j] < 0) continue;
            const double e[3] = {rotation[j], rotation[3 + j], rotation[6 + j]};
            for (int c = 0; c < n; ++c) row[c] = e[0] * M[c] + e[1] * M[n + c] + e[2] * M[2 * n + c];
            BOUND(row, e[0] * h[0] + e[1] * h[1] + e[2] * h[2], limits[j]);
        }
        for (int j = 0; j < 3; ++j)
            if (limits[3 + j] >= 0) BOUND(M + (3 + j) * n, h[3 + j], limits[3 + j]);
    } else {
        const double force = limits[0], torque = limits[1];
        if (force >= 0) {
            const double inner = force * cos(M_PI / ALLOC_FACES);
            for (int k = 0; k < ALLOC_FACES; ++k) {
                const double angle = 2 * M_PI * k / ALLOC_FACES, ca = cos(angle), sa = sin(angle);
                for (int i = 0; i < n; ++i) A[m * n + i] = -(ca * M[i] + sa * M[n + i]);
                b[m++] = ca * h[0] + sa * h[1] - inner;
            }
        }
        if (torque >= 0) BOUND(M + 2 * n, h[2], torque);
    }
    const double *joints = limits + (rotation ? 6 : 2);
    for (int k = 0; k < n - base; ++k)
        if (joints[k] >= 0) BOUND(M + (base + k) * n, h[base + k], joints[k]);
#undef BOUND
    return m;
}

/* u <- u within the actuator limits (limits and rotation as actuator_rows'): in the plane the base force
 * scaled into the circle of `radius` and each torque clipped; in 3-D the force turned into the base's axes
 * and clipped there where a component is beyond its bound (SpatialActuatorLimits.saturate), each torque
 * clipped. */
static void clip_command(int n, double *u, const double *limits, double radius, const double *rotation) {
    if (!rotation) {
        const double size = hypot(u[0], u[1]);
        if (limits[0] >= 0 && size > radius)
            for (int i = 0; i < 2; ++i) u[i] *= radius / size;
        for (int k = 2; k < n; ++k)
            if (limits[k - 1] >= 0) u[k] = fmin(fmax(u[k], -limits[k - 1]), limits[k - 1]);
        return;
    }
    double local[3];
    int beyond = 0;
    for (int i = 0; i < 3; ++i) {
        local[i] = rotation[i] * u[0] + rotation[3 + i] * u[1] + rotation[6 + i] * u[2];
        beyond |= limits[i] >= 0 && fabs(local[i]) > limits[i];
    }
    if (beyond) {
        for (int i = 0; i < 3; ++i)
            if (limits[i] >= 0) local[i] = fmin(fmax(local[i], -limits[i]), limits[i]);
        for (int r = 0; r < 3; ++r)
            u[r] = rotation[3 * r] * local[0] + rotation[3 * r + 1] * local[1] + rotation[3 * r + 2] * local[2];
    }
    for (int k = 3; k < n; ++k)
        if (limits[k] >= 0) u[k] = fmin(fmax(u[k], -limits[k]), limits[k]);
}

/* The actuator-clipped wanted command, the fallback when no solve succeeded: u = M wanted + h with the
 * base force scaled into the polygon's inner circle (in 3-D: within the box) and each torque clipped;
 * a = M^-1 (u - h). */
static void clipped_command(int n, const double *M, const double *h, const double *wanted,
                            const double *limits, const double *rotation, double *a, double *u) {
    double Mc[n * n];
    for (int i = 0; i < n; ++i) u[i] = dot(n, M + i * n, wanted) + h[i];
    clip_command(n, u, limits, rotation ? 0.0 : limits[0] * cos(M_PI / ALLOC_FACES), rotation);
    for (int i = 0; i < n; ++i) a[i] = u[i] - h[i];
    for (int i = 0; i < n * n; ++i) Mc[i] = M[i];
    if (!cholesky_solve(n, Mc, a))
        for (int i = 0; i < n; ++i) a[i] = wanted[i];
}

/* solve_qp on a copy of Q (solve_qp overwrites it). */
static int solve_qp_kept(int n, int m, const double *Q, const double *c, const double *A, const double *b,
                         double *x) {
    double work[n * n];
    for (int i = 0; i < n * n; ++i) work[i] = Q[i];
    return solve_qp(n, m, work, c, A, b, x);
}

/* The allocation of `allocated` (allocation.py's allocate): accelerations a whose generalized force
 * u = M a + h the actuators can give, nearest the wanted ones (weights: n, rho: the weight of |u|^2),
 * by priority: the actuator limits hard, then Eq. 26 (|a_joint| <= a_max), then tracking. Where Eq. 26
 * cannot also be met, its bound is raised to the least the actuators allow (bisection, between a_max
 * and the joints' largest acceleration with the actuator limits alone, to ALLOC_TOLERANCE of it); where
 * no solve succeeds, the actuator-clipped wanted command. Returns the level: ALLOC_MET, ALLOC_RELAXED or
 * ALLOC_FALLBACK. limits and rotation as actuator_rows' (rotation null: the plane, 3 base rows; else the
 * spatial base's 6). */
static int allocate_rows(int n, const double *M, const double *h, const double *wanted, const double *weights,
                         double rho, const double *limits, const double *rotation, double a_max, double *a,
                         double *u) {
    const int base = rotation ? 6 : 3;
    const int rows = (rotation ? 12 : ALLOC_FACES + 2) + 4 * (n - base);
    double Q[n * n], c[n], A[rows * n], b[rows], best[n];
    for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) {
            double sum = 0.0;
            for (int k = 0; k < n; ++k) sum += M[k * n + i] * M[k * n + j];
            Q[i * n + j] = 2 * ((i == j ? weights[i] : 0.0) + rho * sum);
        }
        double sum = 0.0;
        for (int k = 0; k < n; ++k) sum += M[k * n + i] * h[k];
        c[i] = -2 * weights[i] * wanted[i] + 2 * rho * sum;
    }
    const int m_act = actuator_rows(n, M, h, limits, rotation, A, b), m = m_act + 2 * (n - base);
    for (int k = base; k < n; ++k) { /* Eq. 26, last: -a_k >= -a_max, a_k >= -a_max */
        const int row = m_act + 2 * (k - base);
        for (int i = 0; i < n; ++i) A[row * n + i] = i == k ? -1.0 : 0.0, A[(row + 1) * n + i] = i == k ? 1.0 : 0.0;
        b[row] = -a_max, b[row + 1] = -a_max;
    }
    int level = ALLOC_MET;
    if (solve_qp_kept(n, m, Q, c, A, b, a) != QP_OPTIMAL) {
        if (solve_qp_kept(n, m_act, Q, c, A, b, best) != QP_OPTIMAL) { /* the actuator limits alone */
            clipped_command(n, M, h, wanted, limits, rotation, a, u);
            return ALLOC_FALLBACK;
        }
        double lo = a_max, hi = a_max;
        for (int k = base; k < n; ++k) hi = fmax(hi, fabs(best[k]));
        for (int i = 0; i < ALLOC_BISECTIONS && hi - lo > ALLOC_TOLERANCE * hi; ++i) {
            const double mid = 0.5 * (lo + hi);
            for (int row = m_act; row < m; ++row) b[row] = -mid;
            if (solve_qp_kept(n, m, Q, c, A, b, a) == QP_OPTIMAL) {
                hi = mid;
                for (int j = 0; j < n; ++j) best[j] = a[j];
            } else {
                lo = mid;
            }
        }
        level = ALLOC_RELAXED;
        for (int i = 0; i < n; ++i) a[i] = best[i];
    }
    for (int i = 0; i < n; ++i) u[i] = dot(n, M + i * n, a) + h[i];
    clip_command(n, u, limits, rotation ? 0.0 : limits[0], rotation); /* the rows are met to 1e-8 */
    return level;
}

/* The plane's allocation (limits = [base force, base torque, joint torques (n - 3)]). */
static int allocate(int n, const double *M, const double *h, const double *wanted, const double *weights,
                    double rho, const double *limits, double a_max, double *a, double *u) {
    return allocate_rows(n, M, h, wanted, weights, rho, limits, (const double *)0, a_max, a, u);
}
