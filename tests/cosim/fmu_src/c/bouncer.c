/* Test FMU "bouncer": a bouncing ball, h' = v, v' = -g; state event at h = 0 (v -> -e v,
 * counted in bounces); time event at t_kick (v += kick). CS integrates by forward Euler at
 * 1e-4 s with the same events; with early_at_events (FMI 3), doStep returns early at each
 * event. */
#include "bouncer_vars.h"

void model_calc(Inst *in) {
    F64(der_h) = F64(v);
    F64(der_v) = -F64(g);
    F64(z1) = F64(h);
}

size_t model_nx(const Inst *in) { (void)in; return 2; }
size_t model_nz(const Inst *in) { (void)in; return 1; }
void model_get_x(Inst *in, double *x) { x[0] = F64(h); x[1] = F64(v); }
void model_set_x(Inst *in, const double *x) { F64(h) = x[0]; F64(v) = x[1]; }
void model_dx(Inst *in, double *dx) { dx[0] = F64(v); dx[1] = -F64(g); }
void model_z(Inst *in, double *z) { z[0] = F64(h); }

void model_event(Inst *in, bool time_event) {
    in->early_request = VAL(early_at_events).b && in->mode == MODE_STEP;
    if (time_event) F64(v) += F64(kick);
    if (F64(h) <= 0.0 && F64(v) < 0.0) {
        F64(h) = 0.0;
        F64(v) = -F64(e) * F64(v);
        VAL(bounces).i32 += 1;
    }
    if (in->time < F64(t_kick)) {
        in->has_next_event = true;
        in->next_event = F64(t_kick);
    }
}

double model_cs_step(void) { return 1e-4; }
int model_check(Inst *in) { (void)in; return 0; }
