/* wrist_plant_native: the TAWE wrist of paper A as its reduced model in minimal coordinates
 * q = (q_RUD, q_FE), stepped inside the FMU.
 *
 *   M(q) qdd = tau_human + tau_tremor + tau_dist + J_ue(q)^T tau_exo - C(q, qd) qd - h(q, qd)
 *                                                                       (Eq. (1)-(2), paper A)
 *
 * The equations are not written here: wrist_plant_native_kernels.c is generated at build time
 * by fmus/kernel_c.py from plant/wrist/dynamics.py and plant/wrist/kernels.py, the numba
 * kernels that are also exocosim's Python fast path of the reduced model (M, C, h and J_ue in
 * closed form, the loop closure solved exactly), so the FMU and the Python model run the same
 * operations. This file holds the FMU side: parameters, inputs, the sub-step count, outputs.
 *
 * Integrator: classical explicit Runge-Kutta of order 4 (RK4) at ceil(h / max_step_s) equal
 * sub-steps per communication step h, the inputs held (zero-order hold), so every sub-step
 * integrates a smooth right-hand side (no jump inside it). Why RK4:
 *   - the reduced model is not stiff: its fastest modes are the passive wrist, sqrt(K / M)
 *     ~ 26 rad/s (K = 2 N.m/rad, M ~ 3e-3 kg.m2), and the soft stops, sqrt(20 / 3e-3)
 *     ~ 80 rad/s with 67 1/s of damping; at the default 1 ms sub-step |lambda| h <= 0.1, far
 *     inside RK4's stability interval (2.8), so no implicit solve (and no Newton iteration) is
 *     needed;
 *   - fourth order makes the default 1 ms sub-step far more accurate than needed: over the
 *     10 s of paper A's Fig. 3 torque history RK4 at 1 ms is 7e-11 rad from itself at 0.25 ms,
 *     and the Exudyn plant at 0.1 ms internal steps is 2.4e-8 rad from it (6e-9 at 0.05 ms:
 *     the Exudyn reference's own second-order error; tests/fmus/test_wrist_native_fmu.py),
 *     while a second-order method at 1 ms is 1.4e-5 rad off after 2 s (the Exudyn plant's own
 *     figure at 1 ms); the fitted order is 4 (same test file);
 *   - its cost is fixed: four evaluations of the closed forms per sub-step (about 0.18 us
 *     each, 0.9 us per 1 ms step with the FMI calls, from a C importer);
 *   - the one non-smooth term, a stop's spring-damper switching on at a range-of-motion limit,
 *     costs the order only in the sub-step that crosses the limit (a local error O(h^2) once
 *     per crossing; smaller max_step_s sharpens it).
 * The actuator angles are outputs, theta_i = psi_i(q_RUD) + q_FE with their rates J_ue qd; the
 * loop closure holds exactly in minimal coordinates, so constraint_error is 0.
 *
 * Timing (as wrist_plant): doStep(t, h) advances from the state at t with the inputs set
 * before it; the outputs afterwards are the state at t + h; any h > 0. A step whose state
 * leaves the region where the loops close returns Discard and keeps the state at t.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"
#include "util.h"
#include "wrist_plant_native_consts.h"
#include "wrist_plant_native_kernels.h"
#include "wrist_plant_native_vars.h"

#define RUD_MARGIN_RAD (10.0 * 3.14159265358979323846 / 180.0)

struct Model {
    Vars v;
    ModelEnv env;
    double cs[BAKED_CS_LEN];
    double x[4]; /* q_RUD, q_FE, qd_RUD, qd_FE */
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
    memset(m->cs, 0, sizeof m->cs);
    memset(m->x, 0, sizeof m->x);
}

void *model_vars(Model *m) { return &m->v; }

/* a symmetric 2x2 matrix [[a, c], [c, b]] must be positive semi-definite */
static int check_psd(const ModelEnv *env, const char *what, double a, double b, double c) {
    if (a >= 0.0 && b >= 0.0 && a * b - c * c >= -1e-15) return 0;
    model_log(env, MS_ERROR, "parameters %s_rud, %s_fe, %s_coupling: the matrix [[%g, %g], "
              "[%g, %g]] (RUD, FE) must be positive semi-definite (diagonal >= 0 and rud * fe "
              ">= coupling^2)", what, what, what, a, c, c, b);
    return 1;
}

static int check_range(const ModelEnv *env, const char *axis, double lo, double hi) {
    if (lo < hi) return 0;
    model_log(env, MS_ERROR, "parameter rom_%s_min_rad = %g rad must be below rom_%s_max_rad = "
              "%g rad", axis, lo, axis, hi);
    return 1;
}

/* the build's constants, then the FMU parameters in the places the kernels read them */
static void fill_consts(Model *m) {
    const Vars *v = &m->v;
    double *cs = m->cs;
    memcpy(cs, BAKED_CS, sizeof m->cs);
    cs[CS_gx] = v->gravity_x_mps2;
    cs[CS_gy] = v->gravity_y_mps2;
    cs[CS_gz] = v->gravity_z_mps2;
    cs[CS_k_rud] = cs[CS_P_K_rud] = v->stiffness_rud_nm_per_rad;
    cs[CS_k_coupling] = cs[CS_P_K_coupling] = v->stiffness_coupling_nm_per_rad;
    cs[CS_k_fe] = cs[CS_P_K_fe] = v->stiffness_fe_nm_per_rad;
    cs[CS_d_rud] = cs[CS_P_D_rud] = v->damping_rud_nms_per_rad;
    cs[CS_d_coupling] = cs[CS_P_D_coupling] = v->damping_coupling_nms_per_rad;
    cs[CS_d_fe] = cs[CS_P_D_fe] = v->damping_fe_nms_per_rad;
    cs[CS_lo_rud] = v->rom_rud_min_rad;
    cs[CS_hi_rud] = v->rom_rud_max_rad;
    cs[CS_lo_fe] = v->rom_fe_min_rad;
    cs[CS_hi_fe] = v->rom_fe_max_rad;
    cs[CS_P_stop_k] = v->stop_stiffness_nm_per_rad;
    cs[CS_P_stop_d] = v->stop_damping_nms_per_rad;
}

/* the loops must close over the RUD range of motion plus a margin (as WristParams checks) */
static int check_closure(Model *m) {
    double out[4];
    double lo = m->v.rom_rud_min_rad - RUD_MARGIN_RAD, hi = m->v.rom_rud_max_rad + RUD_MARGIN_RAD;
    for (int k = 0; k <= 60; k++) {
        double rud = lo + (hi - lo) * k / 60.0;
        int64_t loop = wrist_actuators(m->cs, rud, 0.0, 0.0, 0.0, out);
        if (loop) {
            model_log(&m->env, MS_ERROR, "parameters rom_rud_min_rad, rom_rud_max_rad: the "
                      "exoskeleton loop %d cannot close at q_RUD = %g rad (within the RUD range "
                      "of motion plus 10 degrees); this build's linkage does not reach so far",
                      (int)loop, rud);
            return 1;
        }
    }
    return 0;
}

static int publish(Model *m) {
    Vars *v = &m->v;
    double out[4];
    int64_t loop = wrist_actuators(m->cs, m->x[0], m->x[1], m->x[2], m->x[3], out);
    if (loop) {
        model_log(&m->env, MS_ERROR, "exoskeleton loop %d cannot close at q = (%g, %g) rad",
                  (int)loop, m->x[0], m->x[1]);
        return MS_ERROR;
    }
    for (int i = 0; i < 2; i++) {
        v->q[i] = m->x[i];
        v->qd[i] = m->x[2 + i];
        v->theta[i] = out[i];
        v->thetad[i] = out[2 + i];
    }
    v->constraint_error = 0.0;
    return MS_OK;
}

int model_init(Model *m, double t0) {
    Vars *v = &m->v;
    (void)t0;
    int bad = vars_check(v, &m->env);
    bad += check_psd(&m->env, "stiffness (N.m/rad)", v->stiffness_rud_nm_per_rad,
                     v->stiffness_fe_nm_per_rad, v->stiffness_coupling_nm_per_rad);
    bad += check_psd(&m->env, "damping (N.m.s/rad)", v->damping_rud_nms_per_rad,
                     v->damping_fe_nms_per_rad, v->damping_coupling_nms_per_rad);
    bad += check_range(&m->env, "rud", v->rom_rud_min_rad, v->rom_rud_max_rad);
    bad += check_range(&m->env, "fe", v->rom_fe_min_rad, v->rom_fe_max_rad);
    for (int i = 0; i < 2; i++) {
        if (!isfinite(v->q0[i]) || !isfinite(v->qd0[i])) {
            model_log(&m->env, MS_ERROR, "parameters q0[%d] = %g rad, qd0[%d] = %g rad/s: the "
                      "initial state must be finite", i + 1, v->q0[i], i + 1, v->qd0[i]);
            bad++;
        }
    }
    if (bad) return MS_ERROR;
    fill_consts(m);
    if (check_closure(m)) return MS_ERROR;
    for (int i = 0; i < 2; i++) {
        m->x[i] = v->q0[i];
        m->x[2 + i] = v->qd0[i];
    }
    if (publish(m) != MS_OK) {
        model_log(&m->env, MS_ERROR, "parameters q0[1], q0[2] = (%g, %g) rad: the initial "
                  "configuration is outside the region where the loops close", v->q0[0],
                  v->q0[1]);
        return MS_ERROR;
    }
    return MS_OK;
}

static int inputs_finite(Model *m, double t) {
    const Vars *v = &m->v;
    static const char *names[] = {"tau_exo", "tau_human", "tau_tremor", "tau_dist"};
    const double *values[] = {v->tau_exo, v->tau_human, v->tau_tremor, v->tau_dist};
    for (int k = 0; k < 4; k++) {
        for (int i = 0; i < 2; i++) {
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
    double lim = v->torque_limit_nm, te[2], tq[2];
    for (int i = 0; i < 2; i++) {
        double e = v->tau_exo[i];
        te[i] = e > lim ? lim : (e < -lim ? -lim : e);   /* the actuators' torque limit */
        tq[i] = v->tau_human[i] + v->tau_tremor[i] + v->tau_dist[i];
    }
    double n = ceil(h / v->max_step_s - 1e-9);
    int64_t n_sub = n < 1.0 ? 1 : (int64_t)n;
    double saved[4];
    memcpy(saved, m->x, sizeof saved);
    int64_t loop = wrist_advance(m->cs, m->x, tq[0], tq[1], te[0], te[1], h, n_sub);
    if (loop || !isfinite(m->x[0] + m->x[1] + m->x[2] + m->x[3])) {
        model_log(&m->env, MS_ERROR, "doStep from t = %g s to %g s: the state left the region "
                  "where the exoskeleton loops close (loop %d) or is not finite, from q = (%g, "
                  "%g) rad; the step is discarded and the state kept at t. Smaller max_step_s "
                  "or smaller torques may help", t, t + h, (int)loop, saved[0], saved[1]);
        memcpy(m->x, saved, sizeof saved);
        return MS_DISCARD;
    }
    return publish(m);
}
