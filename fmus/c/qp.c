/* Quasi-periodic band signals (see qp.h). */
#include "qp.h"

#include <math.h>
#include <string.h>

static double min3(double a, double b, double c) {
    double m = a < b ? a : b;
    return m < c ? m : c;
}

void qp_design(Qp *q, const QpSpec *s, Rng *r) {
    memset(q, 0, sizeof *q);
    int K = s->components < 1 ? 1 : (s->components > QP_KMAX ? QP_KMAX : s->components);
    q->K = K;
    /* the drift widens each line by its modulation rates (Carson's rule: f +- (d + nu + mu));
     * draw the frequencies in the band narrowed by that guard so the spectrum stays inside */
    double fm_on = s->freq_drift_hz > 0.0 && s->freq_drift_rate_hz > 0.0;
    double am_on = s->amp_drift_ratio > 0.0 && s->amp_drift_rate_hz > 0.0;
    double guard = 1.5 * (fm_on ? s->freq_drift_rate_hz : 0.0) +
                   1.5 * (am_on ? s->amp_drift_rate_hz : 0.0);
    double lo = s->f_lo_hz + guard, hi = s->f_hi_hz - guard;
    if (hi < lo) lo = hi = 0.5 * (s->f_lo_hz + s->f_hi_hz);
    double total = 0.0;
    for (int k = 0; k < K; k++) {
        double f = lo + (hi - lo) * rng_uniform(r);
        q->om[k] = UTIL_TWO_PI * f;
        q->ph[k] = UTIL_TWO_PI * rng_uniform(r);
        q->w[k] = 0.5 + 0.5 * rng_uniform(r);
        double nu = s->freq_drift_rate_hz * (0.5 + rng_uniform(r));
        double depth = min3(s->freq_drift_hz, f - lo, hi - f);
        q->fm_ph[k] = UTIL_TWO_PI * rng_uniform(r);
        if (fm_on && depth > 0.0 && nu > 1e-12 * depth) {
            q->fm_om[k] = UTIL_TWO_PI * nu;
            q->beta[k] = depth / nu; /* phase deviation: frequency deviation / rate */
            q->drift = 1;
        } else if (fm_on && depth > 0.0) {
            /* a drift period beyond 1e12 / depth s: over any run the modulation is its limit
             * nu -> 0, a fixed frequency offset (beta = depth / nu would overflow: NaN) */
            q->om[k] += UTIL_TWO_PI * depth * cos(q->fm_ph[k]);
        }
        total += q->w[k];
    }
    q->h2_ph = UTIL_TWO_PI * rng_uniform(r);
    double mu = s->amp_drift_rate_hz * (0.5 + rng_uniform(r));
    q->am_ph = UTIL_TWO_PI * rng_uniform(r);
    if (am_on) {
        q->am_depth = s->amp_drift_ratio;
        q->am_om = UTIL_TWO_PI * mu;
        q->drift = 1;
    }
    q->h2 = s->harmonic2_ratio > 0.0 ? s->harmonic2_ratio * q->w[0] : 0.0;
    total += q->h2;
    double scale = s->amplitude / total;
    for (int k = 0; k < K; k++) q->w[k] *= scale;
    q->h2 *= scale;
}

void qp_eval(const Qp *q, double t, double *value, double *deriv) {
    double v = 0.0, dv = 0.0, s0 = 0.0, c0 = 1.0, dth0 = 0.0;
    for (int k = 0; k < q->K; k++) {
        double th = q->om[k] * t + q->ph[k], dth = q->om[k];
        if (q->beta[k] != 0.0) {
            double a = q->fm_om[k] * t + q->fm_ph[k];
            th += q->beta[k] * sin(a);
            dth += q->beta[k] * q->fm_om[k] * cos(a);
        }
        double s = sin(th), c = cos(th);
        v += q->w[k] * s;
        dv += q->w[k] * c * dth;
        if (k == 0) { s0 = s; c0 = c; dth0 = dth; }
    }
    if (q->h2 != 0.0) { /* sin(2 theta + psi) from sin, cos of theta */
        double s2 = 2.0 * s0 * c0, c2 = c0 * c0 - s0 * s0;
        double sp = sin(q->h2_ph), cp = cos(q->h2_ph);
        v += q->h2 * (s2 * cp + c2 * sp);
        dv += q->h2 * 2.0 * dth0 * (c2 * cp - s2 * sp);
    }
    if (q->am_depth != 0.0) {
        double a = q->am_om * t + q->am_ph;
        double e = 1.0 - 0.5 * q->am_depth * (1.0 - sin(a));
        double de = 0.5 * q->am_depth * q->am_om * cos(a);
        dv = de * v + e * dv;
        v *= e;
    }
    *value = v;
    *deriv = dv;
}

double qp_value(const Qp *q, double t) {
    double v = 0.0, th0 = 0.0;
    for (int k = 0; k < q->K; k++) {
        double th = q->om[k] * t + q->ph[k];
        if (q->beta[k] != 0.0) th += q->beta[k] * sin(q->fm_om[k] * t + q->fm_ph[k]);
        v += q->w[k] * sin(th);
        if (k == 0) th0 = th;
    }
    if (q->h2 != 0.0) v += q->h2 * sin(2.0 * th0 + q->h2_ph);
    if (q->am_depth != 0.0) v *= 1.0 - 0.5 * q->am_depth * (1.0 - sin(q->am_om * t + q->am_ph));
    return v;
}

int qp_eval_integral(const Qp *q, double t, double *value, double *deriv, double *integral) {
    if (q->drift || q->h2 != 0.0) {
        qp_eval(q, t, value, deriv);
        return -1;
    }
    double v = 0.0, dv = 0.0, iv = 0.0;
    for (int k = 0; k < q->K; k++) {
        double th = q->om[k] * t + q->ph[k];
        double s = sin(th), c = cos(th);
        v += q->w[k] * s;
        dv += q->w[k] * q->om[k] * c;
        iv -= q->w[k] * c / q->om[k];
    }
    *value = v;
    *deriv = dv;
    *integral = iv;
    return 0;
}
