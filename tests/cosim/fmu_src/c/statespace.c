/* Test FMU "statespace" (FMI 3 only): x' = A x + B u, y = C x + D u, with the sizes n, m, r
 * structural parameters (arrays with Dimension valueReference). CS takes one forward-Euler
 * step per doStep: x(t + h) = x + h (A x + B u). */
#include "statespace_vars.h"

#define N ((size_t)VAL(n).u64)
#define M ((size_t)VAL(m).u64)
#define R ((size_t)VAL(r).u64)
#define EL(name, i) (in->v[SLOT_##name + (i)].f64)

void model_calc(Inst *in) {
    for (size_t i = 0; i < R; i++) {
        double y = 0.0;
        for (size_t j = 0; j < N; j++) y += EL(C, i * N + j) * EL(x, j);
        for (size_t j = 0; j < M; j++) y += EL(D, i * M + j) * EL(u, j);
        EL(y, i) = y;
    }
}

size_t model_nx(const Inst *in) { return (size_t)in->v[SLOT_n].u64; }
size_t model_nz(const Inst *in) { (void)in; return 0; }
void model_get_x(Inst *in, double *x) { for (size_t i = 0; i < N; i++) x[i] = EL(x, i); }
void model_set_x(Inst *in, const double *x) { for (size_t i = 0; i < N; i++) EL(x, i) = x[i]; }

void model_dx(Inst *in, double *dx) {
    for (size_t i = 0; i < N; i++) {
        double d = 0.0;
        for (size_t j = 0; j < N; j++) d += EL(A, i * N + j) * EL(x, j);
        for (size_t j = 0; j < M; j++) d += EL(B, i * M + j) * EL(u, j);
        dx[i] = d;
    }
}

void model_z(Inst *in, double *z) { (void)in; (void)z; }
void model_event(Inst *in, bool time_event) { (void)in; (void)time_event; }
double model_cs_step(void) { return 1e9; }

int model_check(Inst *in) {
    if (N < 1 || N > 4 || M < 1 || M > 4 || R < 1 || R > 4) {
        core_logf(in, 3, "n, m, r must be 1..4");
        return 1;
    }
    for (size_t i = 0; i < N; i++) EL(x, i) = EL(x0, i);
    return 0;
}
