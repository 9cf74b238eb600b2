/* sea_arm_plant_native: the cable-driven SEA arm of paper B as its reduced model in minimal
 * coordinates (the N_CH active joints, J0 locked), stepped inside the FMU.
 *
 *   M(q) qdd + C(q, qd) qd + g(q) = K (theta - q) + d_s (thetad - qd) - f(q, qd) + tau_e
 *                                   + tau_dist                                   (Eq. (1))
 *   B thetadd + K (theta - q) + d_s (thetad - qd) = u                           (Eq. (2))
 *
 * with f the Table II cable friction of Eq. (14) (zero where it would push along the motion)
 * and the range-of-motion stops, as plant/sea_arm/exudyn_model.py applies them.
 *
 * The equations AND the integrator are generated at build time into
 * sea_arm_plant_native_kernels.c by fmus/kernel_c.py, from plant/sea_arm/dynamics.py and
 * plant/sea_arm/kernels.py (the numba kernels of exocosim's Python reduced model), for this
 * build's number of joints. The integrator, justified in full in plant/sea_arm/dynamics.py: a
 * two-stage singly diagonally implicit Runge-Kutta method, L-stable, stiffly accurate, order 2
 * (Alexander 1977), at ceil(h / max_step_s) equal sub-steps per communication step, inputs
 * held. Implicit because the regularized friction is stiff (J4: 1227 N.m.s/rad over link
 * inertias of 0.05-0.6 kg.m2, eigenvalues up to ~2.5e4 1/s: explicit RK4 would need sub-steps
 * below 0.11 ms); fully solved by Newton's method on each stage (globalized by backtracking)
 * because that stiffness sits in the strongly nonlinear tanh(qd / 0.005), where a once-
 * linearized (Rosenbrock) step lost accuracy and diverged at 1 ms; L-stable so the stiff
 * friction transient is damped within a step instead of ringing; the fast SEA mode (65-160
 * rad/s) is resolved by the default 0.5 ms sub-steps, where the second-order error is 1.4e-6
 * rad after 0.5 s of a hard test (no spring damping, white-noise wearer torque, against scipy's
 * Radau at rtol 1e-10; 3.4e-7 at 0.25 ms, 5.3e-6 at 1 ms) and 1.0e-6 rad over 3 s of smooth
 * torques that make J1, J2 slide and J4 stick, where the Exudyn arm (generalized-alpha) is
 * 2.2e-6 rad off at 0.5 ms and its Richardson extrapolation agrees with this FMU to 7e-8 rad
 * (tests/fmus/test_sea_arm_native_fmu.py, which also fits the order).
 *
 * This file holds the FMU side: parameters, initial state (the rotors start with the springs
 * holding the arm's weight, theta0 = q0 + K^-1 g(q0), as the Exudyn stepper does), inputs
 * (u clipped to +-torque_limit_nm), outputs (tau_o = K (theta - q)). Timing as sea_arm_plant:
 * doStep(t, h) advances from the state at t with the inputs set before it; afterwards the
 * outputs are the state at t + h; any h > 0. A step whose Newton iterations fail even on 1/64
 * of a sub-step returns Discard and keeps the state at t.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"
#include "sea_arm_plant_native_consts.h"
#include "sea_arm_plant_native_kernels.h"
#include "sea_arm_plant_native_vars.h"
#include "util.h"

#define N N_CH

struct Model {
    Vars v;
    ModelEnv env;
    /* the chain (copied from the build's constants), the joint table and the state */
    int64_t axis[N];
    double transform[N * 9], offset[N * 3], base[3], mass[N], com[N * 3], inertia[N * 9];
    double gravity[3];
    double jp[N * JP_COLUMNS];
    double x[4 * N]; /* q, qd, theta, thetad */
    double work[WORK_SIZE];
};

Model *model_new(const ModelEnv *env) {
    Model *m = (Model *)calloc(1, sizeof(Model));
    if (m == NULL) return NULL;
    m->env = *env;
    vars_defaults(&m->v);
    return m;
}

void model_free(Model *m) {
    vars_free(&m->v);
    free(m);
}

void model_reset(Model *m) {
    vars_defaults(&m->v);
    memset(m->x, 0, sizeof m->x);
}

void *model_vars(Model *m) { return &m->v; }

static int check_stops(Model *m) {
    const Vars *v = &m->v;
    int bad = 0;
    for (int j = 0; j < 5; j++) {
        double lo = v->stop_lower_rad[j], hi = v->stop_upper_rad[j];
        if (!(lo <= 0.0 && 0.0 <= hi && lo < hi)) {
            model_log(&m->env, MS_ERROR, "parameters stop_lower_rad[%d] = %g rad and "
                      "stop_upper_rad[%d] = %g rad: the range must be non-empty and contain "
                      "the rest pose q = 0", j + 1, lo, j + 1, hi);
            bad++;
        }
    }
    return bad;
}

static void setup(Model *m) {
    const Vars *v = &m->v;
    for (int i = 0; i < N; i++) m->axis[i] = AXIS[i];
    memcpy(m->transform, TRANSFORM, sizeof m->transform);
    memcpy(m->offset, OFFSET, sizeof m->offset);
    memcpy(m->base, BASE, sizeof m->base);
    memcpy(m->mass, MASS, sizeof m->mass);
    memcpy(m->com, COM, sizeof m->com);
    memcpy(m->inertia, INERTIA, sizeof m->inertia);
    m->gravity[0] = m->gravity[1] = 0.0;
    m->gravity[2] = -v->gravity_mps2;
    for (int r = 0; r < N; r++) {
        int j = ACTIVE_JOINTS[r] - 1;  /* per-joint parameters are indexed by joint J1..J5 */
        double *row = m->jp + r * JP_COLUMNS;
        row[0] = v->sea_stiffness_nm_per_rad[j];
        row[1] = v->sea_damping_nms_per_rad[j];
        row[2] = v->rotor_inertia_kgm2[j];
        row[3] = v->friction_coulomb_nm[j];
        row[4] = v->friction_viscous_nms_per_rad[j];
        row[5] = v->friction_quadratic_nms2_per_rad2[j];
        row[6] = v->stop_lower_rad[j];
        row[7] = v->stop_upper_rad[j];
    }
}

static void publish(Model *m) {
    Vars *v = &m->v;
    for (int i = 0; i < N; i++) {
        v->q[i] = m->x[i];
        v->qd[i] = m->x[N + i];
        v->theta[i] = m->x[2 * N + i];
        v->thetad[i] = m->x[3 * N + i];
        v->tau_o[i] = m->jp[i * JP_COLUMNS] * (m->x[2 * N + i] - m->x[i]);
    }
}

int model_init(Model *m, double t0) {
    Vars *v = &m->v;
    (void)t0;
    int bad = vars_check(v, &m->env) + check_stops(m);
    for (int i = 0; i < N; i++) {
        if (!isfinite(v->q0[i]) || !isfinite(v->qd0[i])) {
            model_log(&m->env, MS_ERROR, "parameters q0[%d] = %g rad, qd0[%d] = %g rad/s: the "
                      "initial state must be finite", i + 1, v->q0[i], i + 1, v->qd0[i]);
            bad++;
        }
    }
    if (bad) return MS_ERROR;
    setup(m);
    double zero[N], M[N * N], nl[N];
    for (int i = 0; i < N; i++) {
        zero[i] = 0.0;
        m->x[i] = v->q0[i];
        m->x[N + i] = 0.0;  /* g(q0) alone: C(q0, 0) = 0 */
    }
    arm_smooth_terms(m->axis, m->transform, m->offset, m->base, m->mass, m->com, m->inertia,
                     m->gravity, m->x, zero, M, nl, m->work);
    for (int i = 0; i < N; i++) {
        m->x[N + i] = v->qd0[i];
        m->x[2 * N + i] = v->q0[i] - nl[i] / m->jp[i * JP_COLUMNS];  /* q0 + g(q0) / K */
        m->x[3 * N + i] = v->qd0[i];
    }
    publish(m);
    return MS_OK;
}

static int inputs_finite(Model *m, double t) {
    const Vars *v = &m->v;
    static const char *names[] = {"u", "tau_e", "tau_dist"};
    const double *values[] = {v->u, v->tau_e, v->tau_dist};
    for (int k = 0; k < 3; k++) {
        for (int i = 0; i < N; i++) {
            if (!isfinite(values[k][i])) {
                model_log(&m->env, MS_ERROR, "doStep at t = %g s: input %s[%d] = %g is not "
                          "finite; the step is not taken", t, names[k], i + 1, values[k][i]);
                return 0;
            }
        }
    }
    return 1;
}

int model_step(Model *m, double t, double h) {
    const Vars *v = &m->v;
    if (!inputs_finite(m, t)) return MS_DISCARD;
    double u[N], tau[N], saved[4 * N];
    for (int r = 0; r < N; r++) {
        double lim = v->torque_limit_nm[ACTIVE_JOINTS[r] - 1], e = v->u[r];
        u[r] = e > lim ? lim : (e < -lim ? -lim : e);       /* the motors' torque limit */
        tau[r] = v->tau_e[r] + v->tau_dist[r];
    }
    double n = ceil(h / v->max_step_s - 1e-9);
    int64_t n_sub = n < 1.0 ? 1 : (int64_t)n;
    memcpy(saved, m->x, sizeof saved);
    int64_t status = arm_advance(m->axis, m->transform, m->offset, m->base, m->mass, m->com,
                                 m->inertia, m->gravity, m->jp,
                                 v->friction_sign_velocity_rad_s, v->stop_stiffness_nm_per_rad,
                                 v->stop_damping_nms_per_rad, m->x, u, tau, h, n_sub,
                                 v->newton_tol, (int64_t)v->smooth_updates, m->work);
    double sum = 0.0;
    for (int i = 0; i < 4 * N; i++) sum += m->x[i];
    if (status || !isfinite(sum)) {
        model_log(&m->env, MS_ERROR, "doStep from t = %g s to %g s: %s (status %d), even on "
                  "1/64 of a sub-step; the step is discarded and the state kept at t. Smaller "
                  "torques or a smaller max_step_s may help", t, t + h,
                  status == 2 ? "a stage matrix is not positive definite" :
                  "Newton's iterations did not converge", (int)status);
        memcpy(m->x, saved, sizeof saved);
        return MS_DISCARD;
    }
    publish(m);
    return MS_OK;
}
