/* human: the wearer. Per channel a healthy intention r1, the target r_target the wearer
 * actually tracks, and a joint torque tau toward it.
 *
 * Intention r1 (parameter intention):
 *   0  r1(t) = offset + a sum of intention_components sinusoids with frequencies drawn in
 *      f_lo_hz..f_hi_hz (paper A: 0.2-0.4 Hz), |r1 - offset| <= amplitude (see qp.h)
 *   1  r1(t) from the CSV table_file, linear between rows (see table.h)
 *   2  a repeated minimum-jerk reach from reach_rest to reach_peak and back, one reach per
 *      reach_duration_s, reach_pause_s at rest between reaches, reach_repeats of them (0:
 *      forever) from reach_start_s (see reach.h; paper B's task, PAPER_B.md 4.2)
 * Each has a closed-form value, derivative and antiderivative (exact for the table).
 *
 * Target. Healthy (impaired = false): r_target = r1. Impaired: the target deviates from the
 * healthy intention g = r1 by an amplitude scale a = impaired_scale[i] about the intention's
 * centre c (offset for 0, the table's first row for 1, reach_rest for 2), an offset
 * o = impaired_offset[i] and a time stretch sigma = impaired_time_stretch about the time
 * origin t0 (reach_start_s for 2, else 0):
 *   r_target(t) = clip(c + a (g(t0 + (t - t0) / sigma) - c) + o, range_lo, range_hi)
 * (r_target_d = 0 while clipped). With a = 1, o = 0, sigma = 1 it is r1 clipped, bit for bit.
 * r1 stays the healthy intention (evaluation only: the motion a healthy wearer would make);
 * r_target is what the impaired wearer tries to do.
 *
 * Torque (parameter law), with e = q - r_target the tracking error:
 *   0  PID of Eq. (7):  tau = -(ki e_I + kp e + kd de/dt),  e_I = int_0^t e dt  (Eq. (8)),
 *      gains of Eq. (49c) by default; PD when ki = 0
 *   1  impedance:       tau = -(stiffness[i] e + damping[i] de/dt)
 * Impaired mode adds the extra damping -impaired_damping[i] qd and, outside the range, a
 * torque -range_stiffness (q - limit) pushing back.
 * Hold: a channel with hold[i] = true is, at every communication point x in the window
 * hold_start_s <= x < hold_end_s, held where it was when the hold began:
 *   tau = -hold_stiffness (q - q_hold) - hold_damping qd   (replacing the law above)
 * and its e_I does not advance over a step that ends in the window. Finally |tau| <= tau_max_nm.
 *
 * Timing: doStep(t, h) uses q(t), qd(t) set before it. The joint is taken to move at the known
 * velocity during the step, q(s) = q(t) + (s - t) qd(t): the error integral advances by
 *   int_t^{t+h} q ds - int_t^{t+h} r_target ds = h q(t) + h^2 qd(t) / 2 - [R(t + h) - R(t)]
 * with R the exact antiderivative of the unclipped target (Simpson's rule only while impaired
 * clipping is active in the step), and the outputs are the intention and target at t + h
 * and the torque at t + h from q(t) + h qd(t) and qd(t). No step size is assumed: the result
 * is right for the 4 ms (250 Hz) of paper A.
 * The hold on this grid: the torque after doStep(t, h) follows the hold law iff t + h is in
 * the window, and at initialization iff the start time is. When the window opens inside a
 * step (t < hold_start_s <= t + h), q_hold is the position predicted at the opening,
 * q(t) + (hold_start_s - t) qd(t); when it opens at or before the start time, q at the start.
 * When it closes inside a step, the normal law is back at the end of that step. A window that
 * contains no communication point has no effect.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "human_vars.h"
#include "model.h"
#include "qp.h"
#include "reach.h"
#include "table.h"
#include "util.h"

struct Model {
    Vars v;
    ModelEnv env;
    Table table; /* owns memory: freed by model_reset and model_free */
    /* private state, cleared by model_reset and model_init */
    Qp intent[N_CH];
    ReachTiming reach;
    double centre[N_CH];      /* centre of the intention, for impaired_scale */
    double t_origin;          /* origin of impaired_time_stretch */
    double stretch_rate;      /* 1 / impaired_time_stretch - 1 */
    int hold_begun;           /* q_hold has been taken */
    double t_last;            /* time of the cached values below */
    double g_last[N_CH];      /* unclipped target at t_last */
    double G_last[N_CH];      /* its antiderivative at t_last */
};

#define PRIVATE_START(m) ((char *)&(m)->intent)
#define PRIVATE_SIZE (sizeof(struct Model) - offsetof(struct Model, intent))

Model *model_new(const ModelEnv *env) {
    Model *m = (Model *)calloc(1, sizeof(Model));
    if (m == NULL) return NULL;
    m->env = *env;
    vars_defaults(&m->v);
    return m;
}

void model_free(Model *m) {
    table_free(&m->table);
    vars_free(&m->v);
    free(m);
}

void model_reset(Model *m) {
    table_free(&m->table);
    vars_defaults(&m->v);
    memset(PRIVATE_START(m), 0, PRIVATE_SIZE);
}

void *model_vars(Model *m) { return &m->v; }

/* The healthy intention r1 of channel c at t: value, derivative and antiderivative. */
static void intention(Model *m, int c, double t, double *r, double *rd, double *R) {
    const Vars *v = &m->v;
    if (v->intention == 1) {
        table_eval(&m->table, (size_t)c, t, r, rd, R);
        return;
    }
    if (v->intention == 2) {
        reach_eval(&m->reach, v->reach_rest[c], v->reach_peak[c], t, r, rd, R);
        return;
    }
    double s, ds, S;
    qp_eval_integral(&m->intent[c], t, &s, &ds, &S); /* no drift: always closed form */
    *r = v->offset[c] + s;
    *rd = ds;
    *R = v->offset[c] * t + S;
}

/* The unclipped target of channel c at t: r1 when healthy, else r1 deviated (scale a about
 * the centre, offset, time stretch sigma), written so that a = 1, o = 0, sigma = 1 give r1's
 * own numbers: with tau = t + (t - t0)(1/sigma - 1) and g = r1(tau),
 *   r = g + (a - 1)(g - c) + o,  rd = a g'(tau) / sigma,
 *   R = sigma G(tau) + (a - 1)(sigma G(tau) - c t) + o t. */
static void target(Model *m, int c, double t, double *r, double *rd, double *R) {
    const Vars *v = &m->v;
    if (!v->impaired) {
        intention(m, c, t, r, rd, R);
        return;
    }
    double sigma = v->impaired_time_stretch, a1 = v->impaired_scale[c] - 1.0;
    double o = v->impaired_offset[c], cc = m->centre[c], g, gd, G;
    intention(m, c, t + (t - m->t_origin) * m->stretch_rate, &g, &gd, &G);
    double Gs = sigma * G, gds = gd / sigma;
    *r = g + a1 * (g - cc) + o;
    *rd = gds + a1 * gds;
    *R = Gs + a1 * (Gs - cc * t) + o * t;
}

static int outside(const Vars *v, int c, double r) {
    return v->impaired && (r < v->range_lo[c] || r > v->range_hi[c]);
}

static double clip(const Vars *v, int c, double r) {
    if (!v->impaired) return r;
    return r < v->range_lo[c] ? v->range_lo[c] : (r > v->range_hi[c] ? v->range_hi[c] : r);
}

/* The hold window contains the communication point x. */
static int hold_active(const Vars *v, double x) {
    return v->hold_start_s <= x && x < v->hold_end_s;
}

/* Torque of channel c for the (predicted) state q, qd and the target r, rd. */
static double torque(const Vars *v, int c, double q, double qd, double r, double rd, int held) {
    double e = q - r, ed = qd - rd, tau;
    if (held)
        tau = -v->hold_stiffness_nm_per_rad * (q - v->q_hold[c])
              - v->hold_damping_nms_per_rad * qd;
    else if (v->law == 0)
        tau = -(v->ki * v->e_int[c] + v->kp * e + v->kd * ed); /* Eq. (7) */
    else
        tau = -(v->stiffness_nm_per_rad[c] * e + v->damping_nms_per_rad[c] * ed);
    if (v->impaired && !held) {
        tau -= v->impaired_damping_nms_per_rad[c] * qd;
        if (q > v->range_hi[c]) tau -= v->range_stiffness_nm_per_rad * (q - v->range_hi[c]);
        else if (q < v->range_lo[c]) tau -= v->range_stiffness_nm_per_rad * (q - v->range_lo[c]);
    }
    if (tau > v->tau_max_nm) tau = v->tau_max_nm;
    if (tau < -v->tau_max_nm) tau = -v->tau_max_nm;
    return tau;
}

static int check(Model *m) {
    const Vars *v = &m->v;
    int bad = vars_check(v, &m->env);
    if (v->intention == 0 && !(v->f_hi_hz >= v->f_lo_hz)) {
        model_log(&m->env, MS_ERROR, "parameter f_hi_hz = %g Hz must not be below f_lo_hz = "
                  "%g Hz", v->f_hi_hz, v->f_lo_hz);
        bad++;
    }
    for (int c = 0; c < N_CH; c++) {
        if (!(v->range_hi[c] > v->range_lo[c])) {
            model_log(&m->env, MS_ERROR, "parameter range_hi[%d] = %g rad must be above "
                      "range_lo[%d] = %g rad", c + 1, v->range_hi[c], c + 1, v->range_lo[c]);
            bad++;
        }
    }
    if (!(v->hold_end_s >= v->hold_start_s)) {
        model_log(&m->env, MS_ERROR, "parameter hold_end_s = %g s must not be below "
                  "hold_start_s = %g s (the hold window is [hold_start_s, hold_end_s))",
                  v->hold_end_s, v->hold_start_s);
        bad++;
    }
    if (v->intention == 1 && (v->table_file == NULL || v->table_file[0] == '\0')) {
        model_log(&m->env, MS_ERROR, "parameter table_file is empty, but intention = 1 reads "
                  "the intention from a CSV table: give its path (or a file in the FMU's "
                  "resources, e.g. intention_example.csv)");
        bad++;
    }
    return bad;
}

/* Private state from the parameters (after check). Returns MS_OK or MS_ERROR. */
static int prepare(Model *m) {
    Vars *v = &m->v;
    if (v->intention == 1 && table_load(&m->table, v->table_file, N_CH, &m->env) != 0)
        return MS_ERROR;
    m->reach = (ReachTiming){v->reach_duration_s, v->reach_pause_s, v->reach_start_s,
                             v->reach_repeats};
    m->t_origin = v->intention == 2 ? v->reach_start_s : 0.0;
    m->stretch_rate = 1.0 / v->impaired_time_stretch - 1.0;
    for (int c = 0; c < N_CH; c++) {
        QpSpec spec = {v->f_lo_hz, v->f_hi_hz, v->intention_components, v->amplitude[c],
                       0.0, 0.0, 0.0, 0.0, 0.0};
        Rng r;
        rng_seed(&r, v->seed, STREAM_INTENTION, (uint32_t)c);
        qp_design(&m->intent[c], &spec, &r);
        m->centre[c] = v->intention == 1 ? m->table.v[c]
                       : (v->intention == 2 ? v->reach_rest[c] : v->offset[c]);
    }
    return MS_OK;
}

/* Publishes r1, r1d, r_target, r_target_d at t from the unclipped target g, gd at t. */
static void publish(Model *m, int c, double t, double g, double gd) {
    Vars *v = &m->v;
    v->r_target[c] = clip(v, c, g);
    v->r_target_d[c] = outside(v, c, g) ? 0.0 : gd;
    if (v->impaired) {
        double R;
        intention(m, c, t, &v->r1[c], &v->r1d[c], &R);
    } else {
        v->r1[c] = g;
        v->r1d[c] = gd;
    }
}

int model_init(Model *m, double t0) {
    Vars *v = &m->v;
    table_free(&m->table);
    memset(PRIVATE_START(m), 0, PRIVATE_SIZE);
    if (check(m) > 0 || prepare(m) != MS_OK) return MS_ERROR;
    m->t_last = t0;
    int held_now = hold_active(v, t0);
    m->hold_begun = held_now;
    for (int c = 0; c < N_CH; c++) {
        double g, gd, G;
        target(m, c, t0, &g, &gd, &G);
        m->g_last[c] = g;
        m->G_last[c] = G;
        publish(m, c, t0, g, gd);
        v->e_int[c] = 0.0;
        v->q_hold[c] = held_now && v->hold[c] ? v->q[c] : 0.0;
        v->tau[c] = torque(v, c, v->q[c], v->qd[c], v->r_target[c], v->r_target_d[c],
                           held_now && v->hold[c]);
    }
    return MS_OK;
}

int model_step(Model *m, double t, double h) {
    Vars *v = &m->v;
    double t1 = t + h;
    int held_now = hold_active(v, t1);
    if (held_now && !m->hold_begun) { /* the window opened in (t, t1] */
        double ts = v->hold_start_s > t ? v->hold_start_s : t;
        for (int c = 0; c < N_CH; c++)
            if (v->hold[c]) v->q_hold[c] = v->q[c] + (ts - t) * v->qd[c];
        m->hold_begun = 1;
    }
    for (int c = 0; c < N_CH; c++) {
        double g0 = m->g_last[c], G0 = m->G_last[c], gd0;
        if (t != m->t_last) target(m, c, t, &g0, &gd0, &G0);
        double g1, gd1, G1;
        target(m, c, t1, &g1, &gd1, &G1);
        double integral_r = G1 - G0;
        if (v->impaired) {
            double gm, gdm, Gm;
            target(m, c, t + 0.5 * h, &gm, &gdm, &Gm);
            if (outside(v, c, g0) || outside(v, c, gm) || outside(v, c, g1)) /* Simpson */
                integral_r = h / 6.0 * (clip(v, c, g0) + 4.0 * clip(v, c, gm) + clip(v, c, g1));
        }
        double q0 = v->q[c], qd0 = v->qd[c];
        int held = held_now && v->hold[c];
        if (!held) v->e_int[c] += h * q0 + 0.5 * h * h * qd0 - integral_r; /* Eq. (8) */
        publish(m, c, t1, g1, gd1);
        v->tau[c] = torque(v, c, q0 + h * qd0, qd0, v->r_target[c], v->r_target_d[c], held);
        m->g_last[c] = g1;
        m->G_last[c] = G1;
    }
    m->t_last = t1;
    return MS_OK;
}
