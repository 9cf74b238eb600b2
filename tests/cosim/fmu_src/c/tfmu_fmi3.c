/* FMI 3.0 interface (model exchange and co-simulation) of the exocosim test FMUs. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "tfmu.h"

typedef struct {
    Inst in; /* first */
    fmi3LogMessageCallback log;
    fmi3InstanceEnvironment env;
    int terminated;
} I3;

#define IN ((Inst *)c)
#define CHECK() do { if (c == NULL) return fmi3Error; } while (0)
#define STUB(fn) do { if (c != NULL) core_logf(IN, 3, fn ": not supported by this test FMU"); \
                      return fmi3Error; } while (0)

static void log_fmi3(Inst *in, int status, const char *msg) {
    I3 *i3 = (I3 *)in;
    if (i3->log) i3->log(i3->env, (fmi3Status)status, status > 1 ? "logStatusError" : "logAll",
                         msg);
}

static I3 *make(fmi3String name, fmi3String token, fmi3InstanceEnvironment env,
                fmi3LogMessageCallback log, int cs) {
    if (token == NULL || strcmp(token, MODEL_TOKEN) != 0) return NULL;
    I3 *i3 = calloc(1, sizeof(I3));
    i3->log = log;
    i3->env = env;
    i3->in.log = log_fmi3;
    i3->in.cs = cs;
    core_init(&i3->in, strdup(name ? name : "tfmu"));
    return i3;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n,
                               const fmi3String cats[]) {
    (void)on; (void)n; (void)cats;
    CHECK();
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token,
                                          fmi3String resources, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                          fmi3LogMessageCallback log) {
    (void)resources; (void)visible; (void)loggingOn;
    return make(name, token, env, log, 0);
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
    const fmi3ValueReference required[], size_t nRequired, fmi3InstanceEnvironment env,
    fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback update) {
    (void)resources; (void)visible; (void)loggingOn; (void)required; (void)nRequired;
    (void)update;
    if (eventModeUsed) return NULL;
    I3 *i3 = make(name, token, env, log, 1);
    if (i3 != NULL) i3->in.early_allowed = earlyReturnAllowed;
    return i3;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
    fmi3ClockUpdateCallback cu, fmi3LockPreemptionCallback lp,
    fmi3UnlockPreemptionCallback up) {
    (void)name; (void)token; (void)resources; (void)visible; (void)loggingOn; (void)env;
    (void)log; (void)cu; (void)lp; (void)up;
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) {
    if (c == NULL) return;
    core_free(IN);
    free((char *)IN->name);
    free(c);
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    CHECK();
    IN->mode = MODE_CONFIG;
    return fmi3OK;
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    CHECK();
    IN->mode = MODE_INSTANTIATED;
    return fmi3OK;
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolDefined, fmi3Float64 tol,
                                       fmi3Float64 start, fmi3Boolean stopDefined,
                                       fmi3Float64 stop) {
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    CHECK();
    IN->time = start;
    IN->mode = MODE_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    CHECK();
    if (model_check(IN) != 0) return fmi3Error;
    if (IN->cs) {
        core_event_update(IN);
        model_z(IN, IN->z_prev);
        IN->mode = MODE_STEP;
    } else {
        IN->mode = MODE_EVENT;
    }
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) { CHECK(); IN->mode = MODE_EVENT; return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance c) { CHECK(); IN->mode = MODE_TERMINATED; return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) {
    CHECK();
    core_free(IN);
    core_init(IN, IN->name);
    return fmi3OK;
}

#define GETSET(T, CT, VT)                                                                     \
    fmi3Status fmi3Get##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,          \
                          CT values[], size_t nValues) {                                      \
        CHECK();                                                                              \
        return (fmi3Status)core_get(IN, "fmi3Get" #T, vr, nvr, values, nValues, VT, 0);       \
    }                                                                                         \
    fmi3Status fmi3Set##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,          \
                          const CT values[], size_t nValues) {                                \
        CHECK();                                                                              \
        return (fmi3Status)core_set(IN, "fmi3Set" #T, vr, nvr, values, nValues, VT, 0);       \
    }
GETSET(Float32, fmi3Float32, T_F32)
GETSET(Float64, fmi3Float64, T_F64)
GETSET(Int8, fmi3Int8, T_I8)
GETSET(UInt8, fmi3UInt8, T_U8)
GETSET(Int16, fmi3Int16, T_I16)
GETSET(UInt16, fmi3UInt16, T_U16)
GETSET(Int32, fmi3Int32, T_I32)
GETSET(UInt32, fmi3UInt32, T_U32)
GETSET(Int64, fmi3Int64, T_I64)
GETSET(UInt64, fmi3UInt64, T_U64)
GETSET(Boolean, fmi3Boolean, T_BOOL)
GETSET(String, fmi3String, T_STR)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         size_t sizes[], fmi3Binary values[], size_t nValues) {
    CHECK();
    return (fmi3Status)core_get_binary(IN, vr, nvr, sizes, values, nValues);
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const size_t sizes[], const fmi3Binary values[], size_t nValues) {
    CHECK();
    return (fmi3Status)core_set_binary(IN, vr, nvr, sizes, values, nValues);
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[]) {
    (void)vr; (void)nvr; (void)values;
    STUB("fmi3GetClock");
}
fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[]) {
    (void)vr; (void)nvr; (void)values;
    STUB("fmi3SetClock");
}
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr,
                                               size_t *n) {
    (void)vr; (void)n;
    STUB("fmi3GetNumberOfVariableDependencies");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference d, size_t e[],
                                       fmi3ValueReference i[], size_t ei[],
                                       fmi3DependencyKind k[], size_t n) {
    (void)d; (void)e; (void)i; (void)ei; (void)k; (void)n;
    STUB("fmi3GetVariableDependencies");
}
fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *s) { (void)s; STUB("fmi3GetFMUState"); }
fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState s) { (void)s; STUB("fmi3SetFMUState"); }
fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *s) {
    (void)s;
    STUB("fmi3FreeFMUState");
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState s, size_t *n) {
    (void)s; (void)n;
    STUB("fmi3SerializedFMUStateSize");
}
fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState s, fmi3Byte b[], size_t n) {
    (void)s; (void)b; (void)n;
    STUB("fmi3SerializeFMUState");
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte b[], size_t n,
                                   fmi3FMUState *s) {
    (void)b; (void)n; (void)s;
    STUB("fmi3DeserializeFMUState");
}
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference u[], size_t nu,
                                        const fmi3ValueReference k[], size_t nk,
                                        const fmi3Float64 s[], size_t ns, fmi3Float64 o[],
                                        size_t no) {
    (void)u; (void)nu; (void)k; (void)nk; (void)s; (void)ns; (void)o; (void)no;
    STUB("fmi3GetDirectionalDerivative");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference u[], size_t nu,
                                    const fmi3ValueReference k[], size_t nk,
                                    const fmi3Float64 s[], size_t ns, fmi3Float64 o[],
                                    size_t no) {
    (void)u; (void)nu; (void)k; (void)nk; (void)s; (void)ns; (void)o; (void)no;
    STUB("fmi3GetAdjointDerivative");
}
fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                  fmi3Float64 iv[], fmi3IntervalQualifier q[]) {
    (void)vr; (void)n; (void)iv; (void)q;
    STUB("fmi3GetIntervalDecimal");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                   fmi3UInt64 ct[], fmi3UInt64 r[], fmi3IntervalQualifier q[]) {
    (void)vr; (void)n; (void)ct; (void)r; (void)q;
    STUB("fmi3GetIntervalFraction");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                               fmi3Float64 s[]) {
    (void)vr; (void)n; (void)s;
    STUB("fmi3GetShiftDecimal");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                fmi3UInt64 ct[], fmi3UInt64 r[]) {
    (void)vr; (void)n; (void)ct; (void)r;
    STUB("fmi3GetShiftFraction");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                  const fmi3Float64 iv[]) {
    (void)vr; (void)n; (void)iv;
    STUB("fmi3SetIntervalDecimal");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                   const fmi3UInt64 ct[], const fmi3UInt64 r[]) {
    (void)vr; (void)n; (void)ct; (void)r;
    STUB("fmi3SetIntervalFraction");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                               const fmi3Float64 s[]) {
    (void)vr; (void)n; (void)s;
    STUB("fmi3SetShiftDecimal");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                const fmi3UInt64 ct[], const fmi3UInt64 r[]) {
    (void)vr; (void)n; (void)ct; (void)r;
    STUB("fmi3SetShiftFraction");
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) { STUB("fmi3EvaluateDiscreteStates"); }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                    const fmi3Int32 o[], fmi3Float64 v[], size_t nv) {
    (void)vr; (void)n; (void)o; (void)v; (void)nv;
    STUB("fmi3GetOutputDerivatives");
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference r, fmi3Float64 t) {
    (void)r; (void)t;
    STUB("fmi3ActivateModelPartition");
}
fmi3Status fmi3EnterStepMode(fmi3Instance c) { CHECK(); IN->mode = MODE_STEP; return fmi3OK; }

/* -- model exchange ------------------------------------------------------------------------ */
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *again, fmi3Boolean *terminate,
                                    fmi3Boolean *nominalsChanged, fmi3Boolean *valuesChanged,
                                    fmi3Boolean *nextDefined, fmi3Float64 *nextTime) {
    CHECK();
    core_event_update(IN);
    *again = false;
    *terminate = IN->terminate;
    *nominalsChanged = false;
    *valuesChanged = true;
    *nextDefined = IN->has_next_event;
    *nextTime = IN->next_event;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    CHECK();
    IN->mode = MODE_CONT;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetPrior,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminate) {
    (void)noSetPrior;
    CHECK();
    *enterEventMode = false;
    *terminate = false;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 t) { CHECK(); IN->time = t; return fmi3OK; }

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx) {
    CHECK();
    return (fmi3Status)core_me_array(IN, 'X', (double *)x, nx);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
    CHECK();
    return (fmi3Status)core_me_array(IN, 'x', x, nx);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t nx) {
    CHECK();
    return (fmi3Status)core_me_array(IN, 'd', dx, nx);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t nz) {
    CHECK();
    return (fmi3Status)core_me_array(IN, 'z', z, nz);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
    CHECK();
    return (fmi3Status)core_me_array(IN, 'n', x, nx);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nz) {
    CHECK();
    *nz = model_nz(IN);
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nx) {
    CHECK();
    *nx = model_nx(IN);
    return fmi3OK;
}

/* -- co-simulation ------------------------------------------------------------------------- */
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetPrior,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    (void)noSetPrior;
    CHECK();
    *eventHandlingNeeded = false;
    *terminateSimulation = false;
    *earlyReturn = false;
    if (((I3 *)c)->terminated) {
        core_logf(IN, 3, "fmi3DoStep: the simulation was terminated at t = %g", IN->time);
        return fmi3Error;
    }
    if (fabs(t - IN->time) > 1e-9 * fmax(1.0, fabs(t))) {
        core_logf(IN, 3, "fmi3DoStep: currentCommunicationPoint %g is not the FMU's time %g",
                  t, IN->time);
        return fmi3Error;
    }
    int r = core_do_step(IN, t + h);
    if (r == 2) {
        *earlyReturn = true; /* at an internal event, not stopping (section 4.2.1) */
    } else if (r == 1) {
        ((I3 *)c)->terminated = 1;
        *terminateSimulation = true;
        /* stopped inside the step: say where if allowed, else hold to the step's end */
        if (IN->early_allowed && IN->time < t + h) *earlyReturn = true;
        else IN->time = t + h;
    }
    *lastSuccessfulTime = IN->time;
    return fmi3OK;
}
