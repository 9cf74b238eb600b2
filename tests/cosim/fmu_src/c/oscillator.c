/* Test FMU "oscillator" (model exchange only): mass x'' = F - k x - c x'. */
#include "oscillator_vars.h"

void model_calc(Inst *in) {
    F64(der_x) = F64(v);
    F64(der_v) = (F64(F) - F64(k) * F64(x) - F64(c) * F64(v)) / F64(mass);
}

size_t model_nx(const Inst *in) { (void)in; return 2; }
size_t model_nz(const Inst *in) { (void)in; return 0; }
void model_get_x(Inst *in, double *x) { x[0] = F64(x); x[1] = F64(v); }
void model_set_x(Inst *in, const double *x) { F64(x) = x[0]; F64(v) = x[1]; }
void model_dx(Inst *in, double *dx) { model_calc(in); dx[0] = F64(der_x); dx[1] = F64(der_v); }
void model_z(Inst *in, double *z) { (void)in; (void)z; }
void model_event(Inst *in, bool time_event) { (void)in; (void)time_event; }
double model_cs_step(void) { return 1e-4; }
int model_check(Inst *in) { (void)in; return 0; }
