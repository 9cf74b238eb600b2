/* Test FMU "stopper": x' = rate; at the time event t = t_stop it asks to terminate
 * (FMI 2: doStep returns Discard and fmi2Terminated is true; FMI 3: terminateSimulation, with
 * earlyReturn at t_stop when the importer allows it; ME: terminateSimulation in the event
 * update). */
#include "stopper_vars.h"

void model_calc(Inst *in) {
    VAL(der_x).f64 = F64(rate);
    VAL(alive).b = !in->terminate;
}

size_t model_nx(const Inst *in) { (void)in; return 1; }
size_t model_nz(const Inst *in) { (void)in; return 0; }
void model_get_x(Inst *in, double *x) { x[0] = F64(x); }
void model_set_x(Inst *in, const double *x) { F64(x) = x[0]; }
void model_dx(Inst *in, double *dx) { dx[0] = F64(rate); }
void model_z(Inst *in, double *z) { (void)in; (void)z; }

void model_event(Inst *in, bool time_event) {
    if (time_event) {
        in->terminate = true;
        return;
    }
    if (!in->terminate && in->time < F64(t_stop)) {
        in->has_next_event = true;
        in->next_event = F64(t_stop);
    }
}

double model_cs_step(void) { return 1e9; }
int model_check(Inst *in) { (void)in; return 0; }
