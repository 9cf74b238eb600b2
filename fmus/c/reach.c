/* Minimum-jerk reach task (see reach.h). */
#include "reach.h"

#include <math.h>

/* The minimum-jerk shape phi(s) = 10 s^3 - 15 s^4 + 6 s^5, its derivative 30 s^2 (1 - s)^2
 * and its integral Phi(s) = 5/2 s^4 - 3 s^5 + s^6 from 0 (Phi(1) = 1/2). */
static double phi(double s) { return s * s * s * (10.0 + s * (-15.0 + 6.0 * s)); }
static double dphi(double s) { double w = s * (1.0 - s); return 30.0 * w * w; }
static double Phi(double s) { double s2 = s * s; return s2 * s2 * (2.5 + s * (-3.0 + s)); }

void reach_eval(const ReachTiming *tm, double rest, double peak, double t, double *value,
                double *deriv, double *integral) {
    double T = tm->duration_s, half = 0.5 * T, period = T + tm->pause_s;
    double u = t - tm->start_s, shape = 0.0, dshape = 0.0, area = 0.0; /* area: A(t) */
    if (u > 0.0) {
        double w = fmod(u, period);                        /* exact, in [0, period) */
        double k = round((u - w) / period);                /* whole repetitions before */
        u = w;
        if (tm->repeats > 0 && k >= (double)tm->repeats) {
            area = (double)tm->repeats * half;             /* at rest after the last */
        } else if (u < half) {                             /* out */
            double s = u / half;
            shape = phi(s);
            dshape = dphi(s) / half;
            area = k * half + half * Phi(s);
        } else if (u < T) {                                /* back */
            double s = (T - u) / half;
            shape = phi(s);
            dshape = -dphi(s) / half;
            area = k * half + half * (1.0 - Phi(s));       /* T/4 out + (T/2)(1/2 - Phi) */
        } else {                                           /* pause */
            area = (k + 1.0) * half;
        }
    }
    double d = peak - rest;
    *value = rest + d * shape;
    *deriv = d * dshape;
    *integral = rest * t + d * area;
}
