/* A repeated minimum-jerk reach: out from a rest pose to a peak and back, in closed form.
 *
 * One repetition lasts T = duration_s: out in T/2, back in T/2, each way the minimum-jerk
 * profile phi(s) = 10 s^3 - 15 s^4 + 6 s^5 (Flash & Hogan 1985) of the normalized time
 * s in [0, 1], which starts and ends with zero velocity and acceleration; then pause_s at
 * rest. Repetition k (0-based) starts at start_s + k (T + pause_s); before start_s and after
 * the last of `repeats` repetitions (0: forever) the pose is the rest pose. With
 * D = peak - rest and u = t - start_s - k (T + pause_s) the time into repetition k:
 *
 *   value(t) = rest + D phi(2u/T)            u in [0, T/2)
 *            = rest + D phi(2(T - u)/T)      u in [T/2, T)
 *            = rest                          u in [T, T + pause_s)
 *
 * integral(t) is the antiderivative rest t + D A(t), A(t) = int_start^t of the shape, exact:
 * each half of a repetition adds (T/2) Phi(1) = T/4 with Phi(s) = int_0^s phi = 5/2 s^4 -
 * 3 s^5 + s^6, so A counts whole repetitions as k T/2 and never accumulates floats. */
#ifndef EXOCOSIM_REACH_H
#define EXOCOSIM_REACH_H

typedef struct {
    double duration_s; /* T > 0 */
    double pause_s;    /* >= 0 */
    double start_s;    /* time of the first reach */
    int repeats;       /* number of repetitions, 0: forever */
} ReachTiming;

/* Value, time derivative and antiderivative at t of the reach from rest to peak. */
void reach_eval(const ReachTiming *tm, double rest, double peak, double t, double *value,
                double *deriv, double *integral);

#endif
