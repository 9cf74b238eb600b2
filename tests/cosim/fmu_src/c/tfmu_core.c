/* Generic value store and integrator of the exocosim test FMUs (see tfmu.h). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tfmu.h"

static const char *TYPE_NAMES[] = {"Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16",
                                   "Int32", "UInt32", "Int64", "UInt64", "Boolean", "String",
                                   "Binary", "Enumeration", "Clock"};

void core_logf(Inst *in, int status, const char *fmt, ...) {
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (in->log != NULL) in->log(in, status, buf);
}

void core_init(Inst *in, const char *name) {
    memset(in->v, 0, sizeof in->v);
    in->name = name;
    in->time = 0.0;
    in->mode = MODE_INSTANTIATED;
    model_starts(in);
}

void core_free(Inst *in) {
    for (int i = 0; i < TF_MAX_STR; i++) {
        free(in->s[i]);
        free(in->bin[i]);
        in->s[i] = NULL;
        in->bin[i] = NULL;
    }
}

const VarDef *core_var(unsigned vr) {
    for (size_t i = 0; i < NVARS; i++)
        if (VARS[i].vr == vr) return &VARS[i];
    return NULL;
}

size_t core_len(const Inst *in, const VarDef *d) {
    size_t n = 1;
    for (int k = 0; k < d->ndims; k++) {
        if (d->fixed[k]) {
            n *= d->fixed[k];
        } else {
            const VarDef *p = core_var(d->dim_vr[k]);
            n *= p ? (size_t)in->v[p->slot].u64 : 0;
        }
    }
    return n;
}

static int type_ok(VType want, VType have, int fmi2) {
    if (want == have) return 1;
    if (have == T_ENUM) return fmi2 ? want == T_I32 : want == T_I64;
    return 0;
}

static void put(void *values, size_t k, VType want, const Val *src, VType have, int fmi2) {
    switch (want) {
    case T_F64: ((double *)values)[k] = src->f64; break;
    case T_F32: ((float *)values)[k] = src->f32; break;
    case T_I8: ((int8_t *)values)[k] = src->i8; break;
    case T_U8: ((uint8_t *)values)[k] = src->u8; break;
    case T_I16: ((int16_t *)values)[k] = src->i16; break;
    case T_U16: ((uint16_t *)values)[k] = src->u16; break;
    case T_I32: ((int32_t *)values)[k] = have == T_ENUM ? (int32_t)src->i64 : src->i32; break;
    case T_U32: ((uint32_t *)values)[k] = src->u32; break;
    case T_I64: ((int64_t *)values)[k] = src->i64; break;
    case T_U64: ((uint64_t *)values)[k] = src->u64; break;
    case T_BOOL:
        if (fmi2) ((int *)values)[k] = src->b; else ((bool *)values)[k] = src->b;
        break;
    default: break;
    }
}

static void take(const void *values, size_t k, VType want, Val *dst, VType have, int fmi2) {
    switch (want) {
    case T_F64: dst->f64 = ((const double *)values)[k]; break;
    case T_F32: dst->f32 = ((const float *)values)[k]; break;
    case T_I8: dst->i8 = ((const int8_t *)values)[k]; break;
    case T_U8: dst->u8 = ((const uint8_t *)values)[k]; break;
    case T_I16: dst->i16 = ((const int16_t *)values)[k]; break;
    case T_U16: dst->u16 = ((const uint16_t *)values)[k]; break;
    case T_I32:
        if (have == T_ENUM) dst->i64 = ((const int32_t *)values)[k];
        else dst->i32 = ((const int32_t *)values)[k];
        break;
    case T_U32: dst->u32 = ((const uint32_t *)values)[k]; break;
    case T_I64: dst->i64 = ((const int64_t *)values)[k]; break;
    case T_U64: dst->u64 = ((const uint64_t *)values)[k]; break;
    case T_BOOL:
        dst->b = fmi2 ? ((const int *)values)[k] != 0 : ((const bool *)values)[k];
        break;
    default: break;
    }
}

static const VarDef *lookup(Inst *in, const char *fn, unsigned vr, VType want, int fmi2) {
    const VarDef *d = core_var(vr);
    if (d == NULL) {
        core_logf(in, 3, "%s: unknown value reference %u", fn, vr);
        return NULL;
    }
    if (!type_ok(want, d->type, fmi2)) {
        core_logf(in, 3, "%s: %s is not allowed for value reference %u (a %s)", fn,
                  TYPE_NAMES[want], vr, TYPE_NAMES[d->type]);
        return NULL;
    }
    return d;
}

int core_get(Inst *in, const char *fn, const unsigned *vr, size_t nvr, void *values,
             size_t nvalues, VType want, int fmi2) {
    if (in->mode != MODE_INSTANTIATED && in->mode != MODE_CONFIG) model_calc(in);
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        const VarDef *d = lookup(in, fn, vr[i], want, fmi2);
        if (d == NULL) return 3;
        size_t n = core_len(in, d);
        if (k + n > nvalues) {
            core_logf(in, 3, "%s: %zu values for value references that hold more", fn, nvalues);
            return 3;
        }
        for (size_t e = 0; e < n; e++, k++) {
            if (want == T_STR) ((const char **)values)[k] = in->s[d->slot] ? in->s[d->slot] : "";
            else put(values, k, want, &in->v[d->slot + e], d->type, fmi2);
        }
    }
    if (k != nvalues) {
        core_logf(in, 3, "%s: %zu values for value references that hold %zu", fn, nvalues, k);
        return 3;
    }
    return 0;
}

static int settable(Inst *in, const char *fn, const VarDef *d) {
    if (d->settable == 0) {
        core_logf(in, 3, "%s: value reference %u cannot be set", fn, d->vr);
        return 0;
    }
    if (d->settable == 2 && in->mode != MODE_CONFIG) {
        core_logf(in, 3, "%s: the structural parameter %u can be set in Configuration Mode "
                  "only", fn, d->vr);
        return 0;
    }
    return 1;
}

int core_set(Inst *in, const char *fn, const unsigned *vr, size_t nvr, const void *values,
             size_t nvalues, VType want, int fmi2) {
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        const VarDef *d = lookup(in, fn, vr[i], want, fmi2);
        if (d == NULL || !settable(in, fn, d)) return 3;
        size_t n = core_len(in, d);
        if (k + n > nvalues) {
            core_logf(in, 3, "%s: %zu values for value references that hold more", fn, nvalues);
            return 3;
        }
        for (size_t e = 0; e < n; e++, k++) {
            if (want == T_STR) {
                const char *text = ((const char *const *)values)[k];
                free(in->s[d->slot]);
                in->s[d->slot] = strdup(text ? text : "");
            } else {
                take(values, k, want, &in->v[d->slot + e], d->type, fmi2);
            }
        }
    }
    if (k != nvalues) {
        core_logf(in, 3, "%s: %zu values for value references that hold %zu", fn, nvalues, k);
        return 3;
    }
    return 0;
}

int core_set_binary(Inst *in, const unsigned *vr, size_t nvr, const size_t *sizes,
                    const unsigned char *const *values, size_t nvalues) {
    if (nvr != nvalues) return 3;
    for (size_t i = 0; i < nvr; i++) {
        const VarDef *d = lookup(in, "fmi3SetBinary", vr[i], T_BIN, 0);
        if (d == NULL || !settable(in, "fmi3SetBinary", d)) return 3;
        free(in->bin[d->slot]);
        in->bin[d->slot] = malloc(sizes[i] ? sizes[i] : 1);
        memcpy(in->bin[d->slot], values[i], sizes[i]);
        in->binlen[d->slot] = sizes[i];
    }
    return 0;
}

int core_get_binary(Inst *in, const unsigned *vr, size_t nvr, size_t *sizes,
                    const unsigned char **values, size_t nvalues) {
    if (nvr != nvalues) return 3;
    for (size_t i = 0; i < nvr; i++) {
        const VarDef *d = lookup(in, "fmi3GetBinary", vr[i], T_BIN, 0);
        if (d == NULL) return 3;
        sizes[i] = in->binlen[d->slot];
        values[i] = in->bin[d->slot];
    }
    return 0;
}

int core_me_array(Inst *in, char op, double *values, size_t n) {
    if (n != (op == 'z' ? model_nz(in) : model_nx(in))) {
        core_logf(in, 3, "%zu values for %zu %s", n, op == 'z' ? model_nz(in) : model_nx(in),
                  op == 'z' ? "event indicators" : "continuous states");
        return 3;
    }
    switch (op) {
    case 'x': model_get_x(in, values); break;
    case 'X': model_set_x(in, values); break;
    case 'd': model_dx(in, values); break;
    case 'z': model_z(in, values); break;
    default: for (size_t i = 0; i < n; i++) values[i] = 1.0;
    }
    return 0;
}

static double tol(double t) { return 1e-12 * fmax(1.0, fabs(t)); }

void core_event_update(Inst *in) {
    bool time_event = in->has_next_event && in->time >= in->next_event - tol(in->next_event);
    if (time_event) in->has_next_event = false;
    model_event(in, time_event);
}

int core_do_step(Inst *in, double t_end) {
    const double h = model_cs_step();
    double x[TF_MAX_STATES], dx[TF_MAX_STATES], z[TF_MAX_Z];
    size_t nx = model_nx(in), nz = model_nz(in);
    while (in->time < t_end - tol(t_end)) {
        double dt = fmin(h, t_end - in->time);
        double t_next = dt == t_end - in->time ? t_end : in->time + dt;
        bool hit = false;
        if (in->has_next_event && in->next_event <= t_next + tol(t_next)) {
            t_next = in->next_event > in->time ? in->next_event : in->time;
            dt = t_next - in->time;
            hit = true;
        }
        if (nx > 0) {
            model_get_x(in, x);
            model_dx(in, dx);
            for (size_t i = 0; i < nx; i++) x[i] += dt * dx[i]; /* forward Euler */
            model_set_x(in, x);
        }
        in->time = t_next;
        model_z(in, z);
        bool state = false;
        for (size_t i = 0; i < nz; i++)
            if ((in->z_prev[i] > 0) != (z[i] > 0)) state = true;
        if (state || hit) {
            core_event_update(in);
            model_z(in, z);
        }
        memcpy(in->z_prev, z, sizeof(double) * nz);
        if (in->terminate) {
            in->last_successful = in->time;
            return 1;
        }
        if (in->early_request) {
            in->early_request = false;
            if (in->early_allowed && in->time < t_end - tol(t_end)) {
                in->last_successful = in->time;
                return 2;
            }
        }
    }
    in->time = t_end;
    in->last_successful = t_end;
    return 0;
}
