/* A small FMI 2.0 co-simulation FMU that fails on purpose, for the master's fault tests.

   Variables (value references):
     0 u      input  Real         y = u + t after each step (t: the end of the step)
     1 y      output Real
     2 at_s   parameter Real      when to misbehave (time at the start of the step)
     3 mode   parameter Integer   what to do from at_s on:
                0 nothing, 1 return fmi2Error (with a log message), 2 output NaN,
                3 segfault, 4 hang (sleep for ever), 5 abort(), 6 _exit(7), 7 output +inf,
                8 return fmi2Discard, 9 spin for `spin_s` seconds per step (slow but alive)
     4 spin_s parameter Real      busy time per step for mode 9
     5 count  output Real         number of steps made

   Every log message starts with the instance name, so that a test can check which component
   the master attributes it to. */
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "fmi2Functions.h"

typedef struct {
    fmi2Real u, y, at_s, spin_s, count;
    fmi2Integer mode;
    fmi2Real t;
    char name[128];
    fmi2CallbackFunctions cb;
    fmi2Boolean logging;
} Faulty;

static void say(Faulty *f, fmi2Status s, const char *category, const char *msg) {
    if (f->cb.logger) f->cb.logger(f->cb.componentEnvironment, f->name, s, category, "%s: %s",
                                   f->name, msg);
}

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                          fmi2String resources,
                                          const fmi2CallbackFunctions *cb,
                                          fmi2Boolean visible, fmi2Boolean logging) {
    (void)type; (void)guid; (void)resources; (void)visible;
    Faulty *f = calloc(1, sizeof(Faulty));
    if (!f) return NULL;
    strncpy(f->name, name ? name : "?", sizeof(f->name) - 1);
    if (cb) f->cb = *cb;
    f->logging = logging;
    f->at_s = 1e300;
    f->spin_s = 0.0;
    return f;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c) { free(c); }
FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                           const fmi2String cats[]) {
    (void)n; (void)cats; ((Faulty *)c)->logging = on; return fmi2OK;
}
FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_on, fmi2Real tol,
                                           fmi2Real t0, fmi2Boolean stop_on, fmi2Real stop) {
    (void)tol_on; (void)tol; (void)stop_on; (void)stop; ((Faulty *)c)->t = t0; return fmi2OK;
}
FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Faulty *f = c; f->y = f->u + f->t; return fmi2OK;
}
FMI2_Export fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
FMI2_Export fmi2Status fmi2Reset(fmi2Component c) { (void)c; return fmi2OK; }

static fmi2Real *real_ref(Faulty *f, fmi2ValueReference vr) {
    switch (vr) {
        case 0: return &f->u;
        case 1: return &f->y;
        case 2: return &f->at_s;
        case 4: return &f->spin_s;
        case 5: return &f->count;
        default: return NULL;
    }
}

FMI2_Export fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                   fmi2Real v[]) {
    for (size_t i = 0; i < n; i++) {
        fmi2Real *p = real_ref(c, vr[i]);
        if (!p) return fmi2Error;
        v[i] = *p;
    }
    return fmi2OK;
}
FMI2_Export fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                   const fmi2Real v[]) {
    for (size_t i = 0; i < n; i++) {
        fmi2Real *p = real_ref(c, vr[i]);
        if (!p) return fmi2Error;
        *p = v[i];
    }
    return fmi2OK;
}
FMI2_Export fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      fmi2Integer v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 3) return fmi2Error;
        v[i] = ((Faulty *)c)->mode;
    }
    return fmi2OK;
}
FMI2_Export fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      const fmi2Integer v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 3) return fmi2Error;
        ((Faulty *)c)->mode = v[i];
    }
    return fmi2OK;
}
FMI2_Export fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      fmi2Boolean v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK;
}
FMI2_Export fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      const fmi2Boolean v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK;
}
FMI2_Export fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                     fmi2String v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK;
}
FMI2_Export fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                     const fmi2String v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK;
}

static void spin(double seconds) {
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    do {
        clock_gettime(CLOCK_MONOTONIC, &b);
    } while ((b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec) < seconds);
}

FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h,
                                  fmi2Boolean no_prior) {
    (void)no_prior;
    Faulty *f = c;
    f->t = t + h;
    f->count += 1;
    f->y = f->u + f->t;
    if (t < f->at_s) return fmi2OK;
    char msg[160];
    snprintf(msg, sizeof msg, "failing on purpose in mode %d at t = %g s", (int)f->mode, t);
    switch (f->mode) {
        case 1: say(f, fmi2Error, "logStatusError", msg); return fmi2Error;
        case 2: f->y = NAN; return fmi2OK;
        case 3: { volatile int *p = NULL; *p = 1; return fmi2OK; }
        case 4: for (;;) sleep(1000);
        case 5: abort();
        case 6: _exit(7);
        case 7: f->y = INFINITY; return fmi2OK;
        case 8: say(f, fmi2Discard, "logStatusDiscard", msg); return fmi2Discard;
        case 9: spin(f->spin_s); return fmi2OK;
        default: return fmi2OK;
    }
}

/* the rest of the FMI 2.0 CS interface: not supported */
FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)c; (void)s; return fmi2Error;
}
FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    (void)c; (void)s; return fmi2Error;
}
FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)c; (void)s; return fmi2Error;
}
FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    (void)c; (void)s; (void)n; return fmi2Error;
}
FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[],
                                             size_t n) {
    (void)c; (void)s; (void)b; (void)n; return fmi2Error;
}
FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                               fmi2FMUstate *s) {
    (void)c; (void)s; (void)b; (void)n; return fmi2Error;
}
FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c,
                                                    const fmi2ValueReference u[], size_t nu,
                                                    const fmi2ValueReference z[], size_t nz,
                                                    const fmi2Real dv[], fmi2Real dz[]) {
    (void)c; (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; return fmi2Error;
}
FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c,
                                                   const fmi2ValueReference vr[], size_t n,
                                                   const fmi2Integer o[], const fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v; return fmi2Error;
}
FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c,
                                                    const fmi2ValueReference vr[], size_t n,
                                                    const fmi2Integer o[], fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v; return fmi2Error;
}
FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
FMI2_Export fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    (void)c; (void)k; (void)v; return fmi2Error;
}
FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    (void)c; (void)k; (void)v; return fmi2Error;
}
FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k,
                                            fmi2Integer *v) {
    (void)c; (void)k; (void)v; return fmi2Error;
}
FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k,
                                            fmi2Boolean *v) {
    (void)c; (void)k; (void)v; return fmi2Error;
}
FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k,
                                           fmi2String *v) {
    (void)c; (void)k; (void)v; return fmi2Error;
}
