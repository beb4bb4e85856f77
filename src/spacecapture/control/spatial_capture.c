/* One sample of the spatial capture law of spacecapture.control.spatial.SpatialCapture, compiled.
 *
 * The same law as the Python reference, step for step (docs/spatial.md): the model on the chaser-only
 * MuJoCo model (H from mj_fullM, C from mj_rne, the face's Jacobian from mj_jacSite, J_g of Eq. 24), the
 * spring-sensed wrench (Eq. 1-2 in 3-D), the reference (Eq. 23, 25) and the admittance (Eq. 15) on the
 * face's position and its attitude as a rotation vector from R0, closed-loop inverse kinematics through
 * J_g or J_m with the damped solve and the limits of Eq. 26, the joint tracking loop, the base PD of Eq. 9
 * on the quaternion error and the torques of the strategy's base law and torque model (Eq. 10-14), or
 * allocated's allocation; the estimator of a sensed run (SpatialEstimator: rules J, V, B and S in 3-D) on
 * what the sensing plan delivered.
 *
 * Compiled after model/engine.c (its Engine, at(): the engine reached through the addresses the Python
 * bindings loaded), the header of the spatial law's buffers (SPATIAL_LAW, SPATIAL_OUT of
 * spacecapture/buffers.py: CP_<PART>_<FIELD>, MEM_<PART>_<FIELD>, OUT_<FIELD>, the choices' codes) and
 * allocation.c (its Cholesky solve and allocate_rows). @nq@, @nv@ and @N@: the chaser's positions, rates and links.
 *
 * qpos, qvel: the scene's (the chaser's, then the target's free joint), as measured; rel: the target's
 * twist relative to the base as a sensing plan delivered it (6, world axes), read where the estimator's
 * `delivered` is set (a sensed run's samples: from SpatialCompiledLaw in the Python loop, from stepper.c's
 * spatial_measure in the loop in C); otherwise the law forms it from the scene's state (the loop in C
 * hands the planar relative pose there, unread).
 */

/* q <- a b (unit quaternions [w, x, y, z]) */
static void quat_mul(const double *a, const double *b, double *q) {
    q[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
    q[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
    q[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
    q[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
}

/* R (row-major 3 x 3) of a unit quaternion (mju_quat2Mat) */
static void quat_matrix(const double *q, double *R) {
    const double w = q[0], x = q[1], y = q[2], z = q[3];
    R[0] = w * w + x * x - y * y - z * z, R[1] = 2 * (x * y - w * z), R[2] = 2 * (x * z + w * y);
    R[3] = 2 * (x * y + w * z), R[4] = w * w - x * x + y * y - z * z, R[5] = 2 * (y * z - w * x);
    R[6] = 2 * (x * z - w * y), R[7] = 2 * (y * z + w * x), R[8] = w * w - x * x - y * y + z * z;
}

/* the unit quaternion of a rotation matrix (mju_mat2Quat: the largest component first) */
static void matrix_quat(const double *R, double *q) {
    if (R[0] + R[4] + R[8] > 0) {
        q[0] = 0.5 * sqrt(1 + R[0] + R[4] + R[8]);
        q[1] = 0.25 * (R[7] - R[5]) / q[0], q[2] = 0.25 * (R[2] - R[6]) / q[0];
        q[3] = 0.25 * (R[3] - R[1]) / q[0];
    } else if (R[0] > R[4] && R[0] > R[8]) {
        q[1] = 0.5 * sqrt(1 + R[0] - R[4] - R[8]);
        q[0] = 0.25 * (R[7] - R[5]) / q[1], q[2] = 0.25 * (R[1] + R[3]) / q[1];
        q[3] = 0.25 * (R[2] + R[6]) / q[1];
    } else if (R[4] > R[8]) {
        q[2] = 0.5 * sqrt(1 - R[0] + R[4] - R[8]);
        q[0] = 0.25 * (R[2] - R[6]) / q[2], q[1] = 0.25 * (R[1] + R[3]) / q[2];
        q[3] = 0.25 * (R[5] + R[7]) / q[2];
    } else {
        q[3] = 0.5 * sqrt(1 - R[0] - R[4] + R[8]);
        q[0] = 0.25 * (R[3] - R[1]) / q[3], q[1] = 0.25 * (R[2] + R[6]) / q[3];
        q[2] = 0.25 * (R[5] + R[7]) / q[3];
    }
    const double norm = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (int i = 0; i < 4; ++i) q[i] /= norm;
}

/* the rotation vector of a unit quaternion, on the short way round (spatial.py's _quat_vector) */
static void quat_vector(const double *q, double *out) {
    const double sign = q[0] < 0 ? -1.0 : 1.0, w = sign * q[0];
    const double v[3] = {sign * q[1], sign * q[2], sign * q[3]};
    const double s = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    const double scale = s > 0 ? 2.0 * atan2(s, w) / s : 0.0;
    for (int i = 0; i < 3; ++i) out[i] = s > 0 ? v[i] * scale : 0.0;
}

/* C <- A B^T (3 x 3, row-major) */
static void times_transposed(const double *A, const double *B, double *C) {
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) C[r * 3 + c] = A[r * 3] * B[c * 3] + A[r * 3 + 1] * B[c * 3 + 1] +
                                                    A[r * 3 + 2] * B[c * 3 + 2];
}

/* the rotation vector of the turn A B^T (spatial.py's rotation_vector of A @ B.T) */
static void turn_vector(const double *A, const double *B, double *out) {
    double R[9], q[4];
    times_transposed(A, B, R);
    matrix_quat(R, q);
    quat_vector(q, out);
}

/* the rotation exp(vector) R0 (spatial.py's _rotation_of(vector) @ R0) */
static void turned(const double *vector, const double *R0, double *out) {
    const double angle = sqrt(vector[0] * vector[0] + vector[1] * vector[1] + vector[2] * vector[2]);
    double R[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    if (angle > 0) {
        const double s = sin(angle / 2) / angle;
        const double q[4] = {cos(angle / 2), vector[0] * s, vector[1] * s, vector[2] * s};
        quat_matrix(q, R);
    }
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) out[r * 3 + c] = R[r * 3] * R0[c] + R[r * 3 + 1] * R0[3 + c] +
                                                      R[r * 3 + 2] * R0[6 + c];
}

/* out <- R v */
static void rotate(const double *R, const double *v, double *out) {
    for (int r = 0; r < 3; ++r) out[r] = R[r * 3] * v[0] + R[r * 3 + 1] * v[1] + R[r * 3 + 2] * v[2];
}

/* H (nv x nv), C (nv), J (6 x nv: the face's [linear; angular] world velocity per rate) and J_g (6 x N) =
 * J_m - J_b H_bb^-1 H_bm (Eq. 24) at q, qd: SpatialModel.terms; the data left at q */
static void spatial_terms(const double *q, const double *qd, const double *p, double *H, double *C, double *J,
                          double *Jg) {
    enum { nv = @nv@, N = @N@ };
    Engine e = at(q, p, 1);
    e.make_m(e.m, e.d);
    e.full_m(e.m, e.d, H);
    memcpy(e.d->qvel, qd, sizeof(double) * nv);
    e.com_vel(e.m, e.d);
    e.rne(e.m, e.d, 0, C);
    e.jac_site(e.m, e.d, J, J + 3 * nv, (int)e.site);
    double X[6 * N]; /* H_bb^-1 H_bm, column by column */
    for (int k = 0; k < N; ++k) {
        double Hbb[36], x[6];
        for (int r = 0; r < 6; ++r) {
            for (int c = 0; c < 6; ++c) Hbb[r * 6 + c] = H[r * nv + c];
            x[r] = H[r * nv + 6 + k];
        }
        cholesky_solve(6, Hbb, x);
        for (int r = 0; r < 6; ++r) X[r * N + k] = x[r];
    }
    for (int r = 0; r < 6; ++r)
        for (int k = 0; k < N; ++k) {
            double s = J[r * nv + 6 + k];
            for (int c = 0; c < 6; ++c) s -= J[r * nv + c] * X[c * N + k];
            Jg[r * N + k] = s;
        }
}

/* the face's task pose (centre, rotation vector from R0) and its attitude, at the data's positions */
static void face(const double *p, const double *R0, double *pose, double *R) {
    Engine e;
    memcpy(&e, p, sizeof e);
    const mjtNum *x = e.d->site_xpos + 3 * e.site, *xmat = e.d->site_xmat + 9 * e.site;
    for (int i = 0; i < 3; ++i) pose[i] = x[i];
    for (int i = 0; i < 9; ++i) R[i] = xmat[i];
    turn_vector(R, R0, pose + 3);
}

/* the spring-sensed wrench (Eq. 1-2 in 3-D: SpatialSpringSensor.wrench) at the data's positions: the axial
 * spring along the tool axis (the slider's x), the hinges' moments about their world axes */
static void sensed_wrench(const double *q, const double *qd, const double *p, const double *cp, double *wrench) {
    enum { N = @N@ };
    Engine e;
    memcpy(&e, p, sizeof e);
    const mjtNum *slider = e.d->xmat + 9 * (long long)cp[CP_LAW_SLIDER];
    const mjtNum *hz = e.d->xaxis + 3 * (long long)cp[CP_LAW_HINGES];
    const mjtNum *hy = e.d->xaxis + 3 * (long long)cp[CP_LAW_HINGES + 1];
    double s[3];
    for (int i = 0; i < 3; ++i) s[i] = cp[CP_SENSOR_K + i] * q[7 + N + i] + cp[CP_SENSOR_C + i] * qd[6 + N + i];
    for (int i = 0; i < 3; ++i) {
        wrench[i] = s[0] * slider[3 * i];
        wrench[3 + i] = s[1] * hz[i] + s[2] * hy[i];
    }
}

/* the target's velocity and angular velocity relative to the base, world axes (spatial.py's
 * relative_twist), from the scene's state */
static void relative_twist(const double *qpos, const double *qvel, double *twist) {
    enum { nq = @nq@, nv = @nv@ };
    double Rb[9], Rt[9], wb[3], wt[3];
    quat_matrix(qpos + 3, Rb);
    quat_matrix(qpos + nq + 3, Rt);
    rotate(Rb, qvel + 3, wb);
    rotate(Rt, qvel + nv + 3, wt);
    for (int i = 0; i < 3; ++i) {
        twist[i] = qvel[nv + i] - qvel[i];
        twist[3 + i] = wt[i] - wb[i];
    }
}

/* y <- y + dt / (T + dt) (u - y), n values: the first-order low-pass filter of time constant T at the
 * control period (estimate.py's low_pass) */
static void low_pass(double *y, const double *u, int n, double dt, double T) {
    const double alpha = dt / (T + dt);
    for (int i = 0; i < n; ++i) y[i] = y[i] + alpha * (u[i] - y[i]);
}

/* the chaser's coordinates and rates the law works with (SpatialEstimator.estimated; rules J and B): the
 * joints low-passed, the base at the pose its PD holds; the measured ones otherwise. q, qd: (nq), (nv) of
 * the scene, the target's copied as measured. */
static void estimated(const double *cp, double *mem, const double *qpos, const double *qvel, double *q,
                      double *qd) {
    enum { nq = @nq@, nv = @nv@, N = @N@ };
    memcpy(q, qpos, sizeof(double) * nq);
    memcpy(qd, qvel, sizeof(double) * nv);
    const double dt = cp[CP_LAW_DT], T = cp[CP_ESTIMATOR_JOINT_FILTER];
    if (T > 0) {
        double *angles = mem + MEM_ESTIMATOR_JOINT_ANGLES, *rates = mem + MEM_ESTIMATOR_JOINT_RATES;
        low_pass(angles, qpos + 7, N, dt, T);
        low_pass(rates, qvel + 6, N, dt, T);
        memcpy(q + 7, angles, sizeof(double) * N);
        memcpy(qd + 6, rates, sizeof(double) * N);
    }
    if (cp[CP_ESTIMATOR_HELD_BASE] != 0.0) {
        memcpy(q, mem + MEM_BASE_POSITION_D, sizeof(double) * 3);
        memcpy(q + 3, mem + MEM_BASE_QUAT_D, sizeof(double) * 4);
    }
}

/* the target's relative twist (6) the reference is keyed on (SpatialEstimator.filtered and in_contact;
 * rules V and S): as delivered (rel) or formed from the measured state, low-passed where twist_filter > 0,
 * and while the spring-sensed force is above the floor (rule S) its velocity along the tool axis the
 * plate's, the face's velocity relative to the base from the estimated rates qd (J's linear rows) */
static void relative_for_reference(const double *cp, double *mem, const double *qpos, const double *qvel,
                                   const double *rel, const double *qd, const double *J, const double *p,
                                   const double *wrench, double *out) {
    enum { nv = @nv@ };
    if (cp[CP_ESTIMATOR_DELIVERED] != 0.0)
        memcpy(out, rel, sizeof(double) * 6);
    else
        relative_twist(qpos, qvel, out);
    const double T = cp[CP_ESTIMATOR_TWIST_FILTER];
    if (T > 0) {
        low_pass(mem + MEM_ESTIMATOR_TWIST, out, 6, cp[CP_LAW_DT], T);
        memcpy(out, mem + MEM_ESTIMATOR_TWIST, sizeof(double) * 6);
    }
    const double force = sqrt(wrench[0] * wrench[0] + wrench[1] * wrench[1] + wrench[2] * wrench[2]);
    if (cp[CP_ESTIMATOR_CONTACT_TWIST] == 0.0 || force <= cp[CP_ESTIMATOR_FLOOR]) return;
    Engine e;
    memcpy(&e, p, sizeof e);
    const mjtNum *x = e.d->xmat + 9 * (long long)cp[CP_LAW_SLIDER];
    const double tool[3] = {x[0], x[3], x[6]};
    double plate = 0.0, given = 0.0;
    for (int i = 0; i < 3; ++i) {
        double v = 0.0;
        for (int c = 0; c < nv; ++c) v += J[i * nv + c] * qd[c];
        plate += tool[i] * (v - qd[i]);
        given += tool[i] * out[i];
    }
    for (int i = 0; i < 3; ++i) out[i] += tool[i] * (plate - given);
}

/* the reference (Eq. 23, 25: SpatialReference.update), then the admittance (Eq. 15: SpatialAdmittance.step) */
static void reference_and_admittance(const double *cp, double *mem, const double *pose, const double *relative,
                                     const double *wrench) {
    const double dt = cp[CP_LAW_DT], xi = cp[CP_REFERENCE_XI], lam = cp[CP_REFERENCE_LAM];
    const double eps = cp[CP_REFERENCE_EPS];
    double *ref = mem + MEM_REFERENCE_VALUE, *xc = mem + MEM_ADMITTANCE_POSE, *xcd = mem + MEM_ADMITTANCE_RATE;
    for (int part = 0; part < 6; part += 3) {
        const double *v = relative + part;
        const double speed = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        const double shift = speed >= eps ? lam * expm1(fmin(speed, 700.0)) : 0.0;
        const double g = speed > 0 ? shift / speed : 0.0;
        for (int i = part; i < part + 3; ++i) ref[i] = xi * pose[i] + (1 - xi) * ref[i] + g * relative[i];
    }
    for (int i = 0; i < 6; ++i) {
        const double a = (wrench[i] - cp[CP_ADMITTANCE_B + i] * xcd[i] -
                          cp[CP_ADMITTANCE_K + i] * (xc[i] - ref[i])) / cp[CP_ADMITTANCE_M + i];
        xcd[i] = xcd[i] + a * dt;
        xc[i] = xc[i] + xcd[i] * dt;
    }
}

/* the joint command (Eq. 24, 26: JointCommand.step) through the task Jacobian Jt (6 x N) for the task
 * twist v (6): the damped least squares J^T (J J^T + 1e-6 I)^-1 v, then the limits */
static void joint_command(const double *cp, double *mem, const double *Jt, const double *v) {
    enum { N = @N@ };
    const double dt = cp[CP_LAW_DT], w_max = cp[CP_JOINTS_RATE_LIMIT], a_max = cp[CP_JOINTS_ACCEL_LIMIT];
    const double *lo = cp + CP_JOINTS_LO, *hi = cp + CP_JOINTS_HI;
    double *ang = mem + MEM_JOINTS_ANGLES, *rat = mem + MEM_JOINTS_RATES, *acc = mem + MEM_JOINTS_ACCELS;
    double M[36], x[6];
    for (int r = 0; r < 6; ++r) {
        for (int c = 0; c < 6; ++c) {
            double s = 0.0;
            for (int k = 0; k < N; ++k) s += Jt[r * N + k] * Jt[c * N + k];
            M[r * 6 + c] = s + (r == c ? 1e-6 : 0.0);
        }
        x[r] = v[r];
    }
    cholesky_solve(6, M, x);
    double room = INFINITY;
    for (int k = 0; k < N; ++k) room = fmin(room, fmin(hi[k] - ang[k], ang[k] - lo[k]));
    const int braking = room < w_max * (w_max + a_max * dt) / (2 * a_max);
    const double tc = fmax(cp[CP_JOINTS_TAU], dt), step = a_max * dt;
    for (int k = 0; k < N; ++k) {
        double wanted = 0.0;
        for (int r = 0; r < 6; ++r) wanted += Jt[r * N + k] * x[r];
        const double a = fmin(fmax((wanted - rat[k]) / tc, -a_max), a_max);
        double r = fmin(fmax(rat[k] + a * dt, -w_max), w_max);
        if (braking) {
            const double up = (sqrt(step * step + 8 * a_max * fmax(hi[k] - ang[k], 0.0)) - step) / 2;
            const double down = (sqrt(step * step + 8 * a_max * fmax(ang[k] - lo[k], 0.0)) - step) / 2;
            r = fmin(fmax(r, -down), up);
        }
        const double angle = fmin(fmax(ang[k] + r * dt, lo[k]), hi[k]);
        acc[k] = (r - rat[k]) / dt;
        rat[k] = r;
        ang[k] = angle;
    }
}

/* the base's wanted acceleration (Eq. 9 in 3-D: SpatialBasePD.acceleration) from the measured base */
static void base_acceleration(const double *cp, const double *mem, const double *qpos, const double *qvel,
                              double *out) {
    double conjugate[4] = {qpos[3], -qpos[4], -qpos[5], -qpos[6]}, turn[4], error[6];
    quat_mul(conjugate, mem + MEM_BASE_QUAT_D, turn);
    for (int i = 0; i < 3; ++i) error[i] = mem[MEM_BASE_POSITION_D + i] - qpos[i];
    quat_vector(turn, error + 3);
    for (int i = 0; i < 6; ++i) out[i] = cp[CP_BASE_KP + i] * error[i] - cp[CP_BASE_KD + i] * qvel[i];
}

/* the base wrench and joint torques that realize the wanted accelerations (SpatialCapture._torques): the
 * coupled model's actuated rows H_aa a + C_a - J_a^T F_e (Eq. 10-14) or the arm's own and D0 a (Eq. 12-13) */
static void torques(const double *cp, const double *H, const double *C, const double *J, const double *wanted,
                    const double *wrench, double *out) {
    enum { nv = @nv@, N = @N@, A = 6 + @N@ };
    const int base_coupled = cp[CP_LAW_BASE_LAW] == BASE_LAW_COUPLED;
    const int torques_coupled = cp[CP_LAW_TORQUES] == TORQUES_COUPLED;
    const int first = base_coupled || torques_coupled ? 0 : 6; /* the arm's own rows: its joints' alone */
    for (int r = first; r < A; ++r) {
        const int from = r < 6 || torques_coupled ? 0 : 6;
        double s = 0.0, jw = 0.0;
        for (int c = from; c < A; ++c) s += H[r * nv + c] * wanted[c];
        for (int i = 0; i < 6; ++i) jw += J[i * nv + r] * wrench[i];
        out[r < 6 ? OUT_BASE_WRENCH + r : OUT_JOINT_TORQUES + r - 6] = s + C[r] - jw;
    }
    if (!base_coupled)
        for (int i = 0; i < 6; ++i) out[OUT_BASE_WRENCH + i] = cp[CP_BASE_D0 + i] * wanted[i];
}

/* allocated (SpatialCapture._allocated): the wanted accelerations (6 + N) realized by the allocation
 * (Eq. 10-14's actuated rows within the box of the base's axes at its attitude quat, the joints' bounds
 * and Eq. 26: allocation.c's allocate_rows, the readable reference control/allocation.py's allocate) */
static void allocated(const double *cp, double *mem, const double *H, const double *C, const double *J,
                      const double *wanted, const double *wrench, const double *quat, double *out) {
    enum { nv = @nv@, N = @N@, A = 6 + @N@ };
    double M[A * A], h[A], weights[A], limits[6 + N], R[9], a[A], u[A];
    for (int r = 0; r < A; ++r) {
        for (int c = 0; c < A; ++c) M[r * A + c] = H[r * nv + c];
        double jw = 0.0;
        for (int i = 0; i < 6; ++i) jw += J[i * nv + r] * wrench[i];
        h[r] = C[r] - jw;
        weights[r] = r < 6 ? cp[CP_ALLOCATION_WEIGHTS + r] : 1.0;
    }
    for (int i = 0; i < 3; ++i) {
        limits[i] = cp[CP_ALLOCATION_FORCE + i];
        limits[3 + i] = cp[CP_ALLOCATION_TORQUE + i];
    }
    for (int k = 0; k < N; ++k) limits[6 + k] = cp[CP_ALLOCATION_JOINT_TORQUES + k];
    quat_matrix(quat, R);
    const int level = allocate_rows(A, M, h, wanted, weights, cp[CP_ALLOCATION_EFFORT], limits, R,
                                    cp[CP_JOINTS_ACCEL_LIMIT], a, u);
    out[OUT_ALLOCATION_LEVEL] = level;
    mem[MEM_ALLOCATION_RELAXED] += level == ALLOC_RELAXED;
    mem[MEM_ALLOCATION_FALLBACK] += level == ALLOC_FALLBACK;
    for (int i = 0; i < 6; ++i) out[OUT_BASE_WRENCH + i] = u[i];
    for (int k = 0; k < N; ++k) {
        out[OUT_JOINT_TORQUES + k] = u[6 + k];
        out[OUT_JOINT_ACCELERATION + k] = a[6 + k];
    }
}

void spatial_capture(const double *restrict qpos, const double *restrict qvel, const double *rel,
                     const double *restrict p, const double *restrict cp, double *restrict mem,
                     double *restrict out) {
    enum { nq = @nq@, nv = @nv@, N = @N@ };
    double H[nv * nv], C[nv], J[6 * nv], Jg[6 * N], pose[6], R[9], wrench[6], relative[6], q[nq], qd[nv];
    const double *R0 = cp + CP_LAW_ORIGIN;
    estimated(cp, mem, qpos, qvel, q, qd);
    spatial_terms(q, qd, p, H, C, J, Jg);
    face(p, R0, pose, R);
    sensed_wrench(q, qd, p, cp, wrench);
    relative_for_reference(cp, mem, qpos, qvel, rel, qd, J, p, wrench, relative);
    reference_and_admittance(cp, mem, pose, relative, wrench);
    for (int i = 0; i < 6; ++i) out[OUT_EE_REF + i] = mem[MEM_REFERENCE_VALUE + i];

    /* the joint command (Eq. 24, 26): the commanded pose's error, springs at rest, through the strategy's
     * Jacobian of the current state */
    double qc[nq], wanted_R[9], error[6], v[6], Jt[6 * N];
    const double *xc = mem + MEM_ADMITTANCE_POSE, *xcd = mem + MEM_ADMITTANCE_RATE;
    memcpy(qc, q, sizeof qc);
    for (int k = 0; k < N; ++k) qc[7 + k] = mem[MEM_JOINTS_ANGLES + k];
    for (int i = 0; i < 3; ++i) qc[7 + N + i] = 0.0;
    at(qc, p, 0);
    face(p, R0, pose, R);
    turned(xc + 3, R0, wanted_R);
    for (int i = 0; i < 3; ++i) error[i] = xc[i] - pose[i];
    turn_vector(wanted_R, R, error + 3);
    const int generalized = cp[CP_LAW_JACOBIAN] == JACOBIAN_GENERALIZED;
    for (int r = 0; r < 6; ++r)
        for (int k = 0; k < N; ++k) Jt[r * N + k] = generalized ? Jg[r * N + k] : J[r * nv + 6 + k];
    for (int i = 0; i < 6; ++i) v[i] = xcd[i] + cp[CP_JOINTS_IK_GAIN] * error[i];
    joint_command(cp, mem, Jt, v);

    /* the accelerations wanted of the base (Eq. 9) and of the joints (tracking, bounded by Eq. 26) */
    double wanted[6 + N];
    const double a_max = cp[CP_JOINTS_ACCEL_LIMIT], kp = cp[CP_LAW_JOINT_KP], kd = cp[CP_LAW_JOINT_KD];
    for (int k = 0; k < N; ++k) {
        const double a = mem[MEM_JOINTS_ACCELS + k] + kd * (mem[MEM_JOINTS_RATES + k] - qd[6 + k]) +
                         kp * (mem[MEM_JOINTS_ANGLES + k] - q[7 + k]);
        wanted[6 + k] = fmin(fmax(a, -a_max), a_max);
        out[OUT_JOINT_ACCELERATION + k] = wanted[6 + k];
    }
    base_acceleration(cp, mem, qpos, qvel, wanted); /* the measured base (the estimator's for the arm) */
    if (cp[CP_LAW_BASE_LAW] == BASE_LAW_ALLOCATED)
        allocated(cp, mem, H, C, J, wanted, wrench, qpos + 3, out);
    else
        torques(cp, H, C, J, wanted, wrench, out);
}
