/* One sample of the impedance capture of spacecapture.control.strategies.ImpedanceCapture, compiled.
 *
 * The same law as the Python reference, step for step (docs/paper-mapping.md): spring sensing (Eq. 1-2),
 * the reference trajectory (Eq. 23, 25), the admittance (Eq. 15), closed-loop inverse kinematics through
 * J_g or J_m with the damped solve and the limits of Eq. 26, the joint tracking loop, the base PD (Eq. 9)
 * and the torques of the strategy's base law and torque model. Appended to the generated chain code,
 * whose terms_jg and ee_pose it calls; @n@ and @N@ are the chain's coordinates and links.
 *
 * q, qd: (n,) chaser coordinates and rates; rel: (6,) target pose and twist relative to the base;
 * p: chain parameters; cp: control parameters (CP_*), mem: controller state, updated in place (MEM_*),
 * out: the command and the declared channels (OUT_*): CP_<PART>_<FIELD> and MEM_<PART>_<FIELD> are the
 * offsets of the parts' fields declared once in spacecapture/buffers.py (IMPEDANCE_LAW), the strategy's
 * choices their named codes (BASE_LAW_*, JACOBIAN_*, TORQUES_*), generated into the header this file is
 * compiled with. The allocation and the
 * linear algebra (cholesky_solve, dot) are allocation.c's, placed before this file.
 */
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* The capture profile (spacecapture/control/profile.py, CaptureProfile.step and _drive, line for line):
 * 1 when it drove the admittance this sample (ref is then the admittance's pose), 0 otherwise. twist: the
 * navigation's, for the plan at the first contact; sensed: the twist the force law follows after it. */
static int profile(const double *cp, double *mem, double dt, const double *pose, const double *wrench,
                   const double *target_pose, const double *twist, const double *sensed) {
    const double budget = cp[CP_PROFILE_BUDGET];
    if (budget <= 0) return 0;
    double *clock = mem + MEM_PROFILE_CLOCK, *stage = mem + MEM_PROFILE_STAGE;
    double *t_c = mem + MEM_PROFILE_CONTACT_TIME, *T = mem + MEM_PROFILE_DURATION;
    double *axis = mem + MEM_PROFILE_AXIS;
    double *v_tc = mem + MEM_PROFILE_TANGENTIAL_SPEED, *p0 = mem + MEM_PROFILE_CONTACT_POSE;
    double *travel = mem + MEM_PROFILE_TRAVEL, *ref = mem + MEM_REFERENCE_VALUE;
    double *last = mem + MEM_PROFILE_LAST_CONTACT;
    double *xc = mem + MEM_ADMITTANCE_POSE, *xcd = mem + MEM_ADMITTANCE_RATE;
    const double *am = cp + CP_ADMITTANCE_M, *ab = cp + CP_ADMITTANCE_B, *ak = cp + CP_ADMITTANCE_K;
    const double m_t = cp[CP_PROFILE_TARGET_MASS], wheel = cp[CP_PROFILE_WHEEL_TORQUE];
    *clock += dt;
    const double felt = hypot(wrench[0], wrench[1]);
    if (*stage == PROFILE_STAGE_WAITING && felt > cp[CP_PROFILE_THRESHOLD]) { /* the first contact */
        /* about the base's centre of mass: the target's translation and its spin */
        const double momentum = m_t * (target_pose[0] * twist[1] - target_pose[1] * twist[0]) +
                                cp[CP_PROFILE_TARGET_INERTIA] * twist[2];
        const int unlimited = wheel < 0;
        *T = unlimited ? 0.0 : fabs(momentum) / (budget * wheel);
        *stage = !unlimited && *T > cp[CP_PROFILE_ENGAGE] ? PROFILE_STAGE_ENGAGED : PROFILE_STAGE_OFF;
        *t_c = *clock;
        axis[0] = cos(pose[2]);
        axis[1] = sin(pose[2]);
        *v_tc = -twist[0] * axis[1] + twist[1] * axis[0];
        for (int i = 0; i < 3; ++i) p0[i] = xc[i];
        *travel = 0.0;
    }
    if (*stage != PROFILE_STAGE_ENGAGED) return 0;
    if (felt > cp[CP_PROFILE_FLOOR]) *last = *clock; /* control.contact_floor: still touching */
    const double elapsed = *clock - *t_c;
    /* handed back to the paper's reference after its time, or once the target has left the plate */
    if (elapsed > *T + cp[CP_PROFILE_HANDBACK] || *clock - *last > cp[CP_PROFILE_END]) {
        *stage = PROFILE_STAGE_OFF;
        for (int i = 0; i < 3; ++i) ref[i] = pose[i];
        return 0;
    }
    const double n0 = axis[0], n1 = axis[1];
    const double to_go = fmax(*T - elapsed, cp[CP_PROFILE_END]);
    const double v_n = sensed[0] * n0 + sensed[1] * n1;
    const double push = -(wrench[0] * n0 + wrench[1] * n1);
    const double wanted = m_t * fmax(0.0, -v_n) / to_go;
    const double rate_n = xcd[0] * n0 + xcd[1] * n1, rate_t = -xcd[0] * n1 + xcd[1] * n0;
    const double acc_n = (-(push - wanted) - ab[0] * (rate_n - v_n)) / am[0];
    const double speed = *v_tc * fmax(0.0, 1.0 - elapsed / *T);
    *travel += speed * dt;
    const double across = -(xc[0] - p0[0]) * n1 + (xc[1] - p0[1]) * n0;
    const double acc_t = (-ab[1] * (rate_t - speed) - ak[1] * (across - *travel)) / am[1];
    const double acc_phi = (wrench[2] - ab[2] * xcd[2] - ak[2] * (xc[2] - p0[2])) / am[2];
    const double acc[3] = {acc_n * n0 - acc_t * n1, acc_n * n1 + acc_t * n0, acc_phi};
    for (int i = 0; i < 3; ++i) {
        xcd[i] = xcd[i] + acc[i] * dt;
        xc[i] = xc[i] + xcd[i] * dt;
        ref[i] = xc[i];
    }
    return 1;
}

/* The coordinates and rates the law works with (ImpedanceCapture._estimated): the joints low-passed with
 * control.joint_filter when it is > 0, the base at the pose its PD holds with held_base_kinematics. */
static void estimated(const double *q_in, const double *qd_in, const double *cp, double *mem, double *q,
                      double *qd) {
    enum { n = @n@, N = @N@ };
    for (int i = 0; i < n; ++i) q[i] = q_in[i], qd[i] = qd_in[i];
    if (cp[CP_ESTIMATOR_JOINT_FILTER] > 0) {
        const double alpha = cp[CP_SETTINGS_DT] / (cp[CP_ESTIMATOR_JOINT_FILTER] + cp[CP_SETTINGS_DT]);
        double *angles = mem + MEM_ESTIMATOR_JOINT_ANGLES, *rates = mem + MEM_ESTIMATOR_JOINT_RATES;
        for (int k = 0; k < N; ++k) {
            angles[k] = angles[k] + alpha * (q[3 + k] - angles[k]);
            rates[k] = rates[k] + alpha * (qd[3 + k] - rates[k]);
            q[3 + k] = angles[k];
            qd[3 + k] = rates[k];
        }
    }
    if (cp[CP_ESTIMATOR_HELD_BASE] != 0.0)
        for (int i = 0; i < 3; ++i) q[i] = mem[MEM_BASE_POSE_D + i];
}

void impedance_capture(const double *restrict q_in, const double *restrict qd_in, const double *rel,
                       const double *restrict p, const double *restrict cp, double *restrict mem,
                       double *restrict out) {
    enum { n = @n@, N = @N@, A = 3 + @N@ };
    double H[n * n], C[n], J[3 * n], Jg[3 * N], pose[3], wrench[3], qc[n], ee_c[3], err[3], v[3];
    double q[n], qd[n];
    estimated(q_in, qd_in, cp, mem, q, qd);
    const double dt = cp[CP_SETTINGS_DT];
    const double xi = cp[CP_REFERENCE_XI], lam = cp[CP_REFERENCE_LAM], eps = cp[CP_REFERENCE_EPS];
    const double *am = cp + CP_ADMITTANCE_M, *ab = cp + CP_ADMITTANCE_B, *ak = cp + CP_ADMITTANCE_K;
    const double *sk = cp + CP_SENSOR_K, *sc = cp + CP_SENSOR_C;
    const double *lo = cp + CP_JOINTS_LO, *hi = cp + CP_JOINTS_HI;
    const double w_max = cp[CP_JOINTS_RATE_LIMIT], a_max = cp[CP_JOINTS_ACCEL_LIMIT];
    const double ik = cp[CP_JOINTS_IK_GAIN];
    const double tau_c = cp[CP_JOINTS_TAU], kp = cp[CP_SETTINGS_JOINT_KP], kd = cp[CP_SETTINGS_JOINT_KD];
    const double *bkp = cp + CP_BASE_KP, *bkd = cp + CP_BASE_KD, *d0 = cp + CP_BASE_D0;
    const double base_law = cp[CP_SETTINGS_BASE_LAW];
    const int base_coupled = base_law == BASE_LAW_COUPLED;
    const int generalized = cp[CP_SETTINGS_JACOBIAN] == JACOBIAN_GENERALIZED;
    const int torques_coupled = cp[CP_SETTINGS_TORQUES] == TORQUES_COUPLED;
    double *ref = mem + MEM_REFERENCE_VALUE;
    double *xc = mem + MEM_ADMITTANCE_POSE, *xcd = mem + MEM_ADMITTANCE_RATE;
    double *ang = mem + MEM_JOINTS_ANGLES, *rat = mem + MEM_JOINTS_RATES, *acc = mem + MEM_JOINTS_ACCELS;
    double *pose_d = mem + MEM_BASE_POSE_D;

    terms_jg(q, qd, p, H, C, J, Jg);
    ee_pose(q, p, pose);
    /* the wrench sensed through the springs (Eq. 1-2), in world axes */
    const double fs = sk[0] * q[n - 2] + sc[0] * qd[n - 2], ts = sk[1] * q[n - 1] + sc[1] * qd[n - 1];
    const double f_e = -fs, tool = pose[2] - q[n - 1];
    wrench[0] = -f_e * cos(tool);
    wrench[1] = -f_e * sin(tool);
    wrench[2] = ts;

    /* the target's twist relative to the base, low-passed when control.relative_twist_filter > 0 */
    const double *target_pose = rel;
    rel = rel + 3;
    double *twist = mem + MEM_ESTIMATOR_TWIST;
    if (cp[CP_ESTIMATOR_TWIST_FILTER] > 0) {
        const double alpha = dt / (cp[CP_ESTIMATOR_TWIST_FILTER] + dt);
        for (int i = 0; i < 3; ++i) twist[i] = twist[i] + alpha * (rel[i] - twist[i]);
        rel = twist;
    }
    /* in contact (control.contact_twist: the springs feel more than control.contact_floor): the target's
     * relative twist the profile's force law follows is the plate's, from the joints and the springs,
     * which see the target better than the navigation does
     * (the profile plans at the first contact with the navigation's: the plate has not yet the target's
     * velocity then; the paper's reference keeps the navigation's: fed the plate's own velocity, Eq. 25's
     * shift would push the plate on) */
    double plate[3];
    const double *sensed = rel;
    if (cp[CP_ESTIMATOR_CONTACT_TWIST] != 0.0 && hypot(wrench[0], wrench[1]) > cp[CP_PROFILE_FLOOR]) {
        for (int i = 0; i < 3; ++i) {
            double s = -qd[i];
            for (int k = 0; k < n; ++k) s += J[i * n + k] * qd[k];
            plate[i] = s;
        }
        sensed = plate;
    }
    if (!profile(cp, mem, dt, pose, wrench, target_pose, rel, sensed)) {
        /* the reference (Eq. 23, 25), keyed on the target's velocity relative to the base */
        const double speed = hypot(rel[0], rel[1]), spin_rate = fabs(rel[2]);
        const double shift = speed >= eps ? lam * expm1(fmin(speed, 700.0)) : 0.0;
        const double g = speed > 0.0 ? shift / speed : 0.0;
        ref[0] = xi * pose[0] + (1 - xi) * ref[0] + g * rel[0];
        ref[1] = xi * pose[1] + (1 - xi) * ref[1] + g * rel[1];
        const double spin = copysign(spin_rate >= eps ? lam * expm1(fmin(spin_rate, 700.0)) : 0.0, rel[2]);
        ref[2] = xi * pose[2] + (1 - xi) * ref[2] + spin;

        /* the admittance (Eq. 15), semi-implicit Euler */
        for (int i = 0; i < 3; ++i) {
            const double a = (wrench[i] - ab[i] * xcd[i] - ak[i] * (xc[i] - ref[i])) / am[i];
            xcd[i] = xcd[i] + a * dt;
            xc[i] = xc[i] + xcd[i] * dt;
        }
    }

    /* the joint command (Eq. 24, 26): inverse kinematics of the commanded pose, springs at rest */
    for (int i = 0; i < n; ++i) qc[i] = q[i];
    for (int k = 0; k < N; ++k) qc[3 + k] = ang[k];
    qc[n - 2] = 0.0;
    qc[n - 1] = 0.0;
    ee_pose(qc, p, ee_c);
    for (int i = 0; i < 3; ++i) err[i] = xc[i] - ee_c[i];
    double wrapped = fmod(err[2] + M_PI, 2 * M_PI);
    if (wrapped < 0) wrapped += 2 * M_PI;
    err[2] = wrapped - M_PI;
    double Jt[3 * N]; /* the Jacobian of the inverse kinematics, 3 x N */
    for (int r = 0; r < 3; ++r)
        for (int k = 0; k < N; ++k) Jt[r * N + k] = generalized ? Jg[r * N + k] : J[r * n + 3 + k];
    for (int i = 0; i < 3; ++i) v[i] = xcd[i] + ik * err[i];
    /* damped least squares: J^T (J J^T + 1e-6 I)^-1 v, a Cholesky solve */
    double M[9];
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
            double s = 0.0;
            for (int k = 0; k < N; ++k) s += Jt[r * N + k] * Jt[c * N + k];
            M[r * 3 + c] = s + (r == c ? 1e-6 : 0.0);
        }
    const double l00 = sqrt(M[0]), l10 = M[3] / l00, l20 = M[6] / l00;
    const double l11 = sqrt(M[4] - l10 * l10), l21 = (M[7] - l20 * l10) / l11;
    const double l22 = sqrt(M[8] - l20 * l20 - l21 * l21);
    const double y0 = v[0] / l00, y1 = (v[1] - l10 * y0) / l11, y2 = (v[2] - l20 * y0 - l21 * y1) / l22;
    const double x2 = y2 / l22, x1 = (y1 - l21 * x2) / l11, x0 = (y0 - l10 * x1 - l20 * x2) / l00;
    double room = INFINITY;
    for (int k = 0; k < N; ++k) room = fmin(room, fmin(hi[k] - ang[k], ang[k] - lo[k]));
    const int braking = room < w_max * (w_max + a_max * dt) / (2 * a_max);
    const double tc = fmax(tau_c, dt), step = a_max * dt;
    for (int k = 0; k < N; ++k) {
        const double wanted = Jt[k] * x0 + Jt[N + k] * x1 + Jt[2 * N + k] * x2;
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

    /* the accelerations asked of the plant: the joints tracking the command, bounded by Eq. 26 */
    double wanted_acc[A];
    for (int i = 0; i < 3; ++i) wanted_acc[i] = bkp[i] * (pose_d[i] - q_in[i]) - bkd[i] * qd_in[i];
    for (int k = 0; k < N; ++k) {
        const double a = acc[k] + kd * (rat[k] - qd[3 + k]) + kp * (ang[k] - q[3 + k]);
        wanted_acc[3 + k] = fmin(fmax(a, -a_max), a_max);
    }

    /* the wrench and torques of the strategy's base law and torque model */
    double u[A];
    for (int r = 0; r < A; ++r) {
        double s = 0.0;
        for (int c = 0; c < A; ++c) s += H[r * n + c] * wanted_acc[c];
        double jw = 0.0;
        for (int i = 0; i < 3; ++i) jw += J[i * n + r] * wrench[i];
        u[r] = s + C[r] - jw;
    }
    for (int i = 0; i < 3; ++i) out[OUT_BASE_WRENCH + i] = base_coupled ? u[i] : d0[i] * wanted_acc[i];
    for (int k = 0; k < N; ++k) {
        if (torques_coupled) {
            out[OUT_JOINT_TORQUES + k] = u[3 + k];
        } else {
            double s = 0.0;
            for (int c = 0; c < N; ++c) s += H[(3 + k) * n + 3 + c] * wanted_acc[3 + c];
            double jw = 0.0;
            for (int i = 0; i < 3; ++i) jw += J[i * n + 3 + k] * wrench[i];
            out[OUT_JOINT_TORQUES + k] = s + C[3 + k] - jw;
        }
    }
    /* allocated: the command the actuators can give, Eq. 26 as constraints */
    if (base_law == BASE_LAW_ALLOCATED) {
        double Maa[A * A], h[A], a_alloc[A], u_alloc[A];
        for (int r = 0; r < A; ++r) {
            for (int c = 0; c < A; ++c) Maa[r * A + c] = H[r * n + c];
            double jw = 0.0;
            for (int i = 0; i < 3; ++i) jw += J[i * n + r] * wrench[i];
            h[r] = C[r] - jw;
        }
        double weights[A], limits[2 + N];
        for (int i = 0; i < A; ++i) weights[i] = i < 3 ? cp[CP_ALLOCATION_WEIGHTS + i] : 1.0;
        limits[0] = cp[CP_ALLOCATION_BASE_FORCE], limits[1] = cp[CP_ALLOCATION_BASE_TORQUE];
        for (int k = 0; k < N; ++k) limits[2 + k] = cp[CP_ALLOCATION_JOINT_TORQUES + k];
        const int level = allocate(A, Maa, h, wanted_acc, weights, cp[CP_ALLOCATION_EFFORT], limits, a_max,
                                   a_alloc, u_alloc);
        out[OUT_ALLOCATION_LEVEL] = level;
        mem[MEM_ALLOCATION_RELAXED] += level == ALLOC_RELAXED;
        mem[MEM_ALLOCATION_FALLBACK] += level == ALLOC_FALLBACK;
        for (int i = 0; i < 3; ++i) out[OUT_BASE_WRENCH + i] = u_alloc[i];
        for (int k = 0; k < N; ++k) out[OUT_JOINT_TORQUES + k] = u_alloc[3 + k];
        for (int k = 0; k < N; ++k) wanted_acc[3 + k] = a_alloc[3 + k];
    }
    /* Eq. 11-14: the base rows given the joint torques and the contact */
    if (base_law == BASE_LAW_GIVEN_TORQUES) {
        double Hjj[N * N], a_j[N];
        for (int k = 0; k < N; ++k) {
            double jw = 0.0, hb = 0.0;
            for (int i = 0; i < 3; ++i) jw += J[i * n + 3 + k] * wrench[i];
            for (int i = 0; i < 3; ++i) hb += H[(3 + k) * n + i] * wanted_acc[i];
            a_j[k] = out[OUT_JOINT_TORQUES + k] + jw - C[3 + k] - hb;
            for (int c = 0; c < N; ++c) Hjj[k * N + c] = H[(3 + k) * n + 3 + c];
        }
        cholesky_solve(N, Hjj, a_j); /* the joint accelerations these torques give with the PD base's */
        for (int i = 0; i < 3; ++i) {
            double s = C[i];
            for (int c = 0; c < 3; ++c) s += H[i * n + c] * wanted_acc[c];
            for (int k = 0; k < N; ++k) s += H[i * n + 3 + k] * a_j[k];
            for (int r = 0; r < 3; ++r) s -= J[r * n + i] * wrench[r];
            out[OUT_BASE_WRENCH + i] = s;
        }
    }
    for (int i = 0; i < 3; ++i) out[OUT_EE_REF + i] = ref[i];
    for (int k = 0; k < N; ++k) out[OUT_JOINT_ACCELERATION + k] = wanted_acc[3 + k];
}
