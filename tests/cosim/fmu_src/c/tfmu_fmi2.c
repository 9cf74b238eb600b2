/* FMI 2.0 interface (model exchange and co-simulation) of the exocosim test FMUs. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "tfmu.h"

typedef struct {
    Inst in; /* first */
    fmi2CallbackFunctions cb;
    int terminated;
} I2;

#define IN ((Inst *)c)
#define CHECK() do { if (c == NULL) return fmi2Error; } while (0)

static void log_fmi2(Inst *in, int status, const char *msg) {
    I2 *i2 = (I2 *)in;
    if (i2->cb.logger) i2->cb.logger(i2->cb.componentEnvironment, in->name, (fmi2Status)status,
                                     status > 1 ? "logStatusError" : "logAll", "%s", msg);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                               const fmi2String cats[]) {
    (void)on; (void)n; (void)cats;
    CHECK();
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)resources; (void)visible; (void)loggingOn;
    if (cb == NULL || guid == NULL || strcmp(guid, MODEL_TOKEN) != 0) return NULL;
    I2 *i2 = calloc(1, sizeof(I2));
    i2->cb = *cb;
    i2->in.log = log_fmi2;
    i2->in.cs = type == fmi2CoSimulation;
    core_init(&i2->in, strdup(name ? name : "tfmu"));
    return i2;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c == NULL) return;
    core_free(IN);
    free((char *)IN->name);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop) {
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    CHECK();
    IN->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK();
    IN->mode = MODE_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK();
    if (model_check(IN) != 0) return fmi2Error;
    if (IN->cs) {
        core_event_update(IN);
        model_z(IN, IN->z_prev);
        IN->mode = MODE_STEP;
    } else {
        IN->mode = MODE_EVENT;
    }
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { CHECK(); IN->mode = MODE_TERMINATED; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) {
    CHECK();
    core_free(IN);
    core_init(IN, IN->name);
    return fmi2OK;
}

#define GETSET(T, CT, VT)                                                                     \
    fmi2Status fmi2Get##T(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,         \
                          CT value[]) {                                                       \
        CHECK();                                                                              \
        return (fmi2Status)core_get(IN, "fmi2Get" #T, vr, nvr, value, nvr, VT, 1);            \
    }                                                                                         \
    fmi2Status fmi2Set##T(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,         \
                          const CT value[]) {                                                 \
        CHECK();                                                                              \
        return (fmi2Status)core_set(IN, "fmi2Set" #T, vr, nvr, value, nvr, VT, 1);            \
    }
GETSET(Real, fmi2Real, T_F64)
GETSET(Integer, fmi2Integer, T_I32)
GETSET(Boolean, fmi2Boolean, T_BOOL)
GETSET(String, fmi2String, T_STR)

#define UNSUPPORTED(decl)                                                                     \
    decl {                                                                                    \
        if (c != NULL) core_logf(IN, 3, "not supported by this test FMU");                    \
        return fmi2Error;                                                                     \
    }
UNSUPPORTED(fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s))
UNSUPPORTED(fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s))
UNSUPPORTED(fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s))
UNSUPPORTED(fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n))
UNSUPPORTED(fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[],
                                             size_t n))
UNSUPPORTED(fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                               fmi2FMUstate *s))
UNSUPPORTED(fmi2Status fmi2GetDirectionalDerivative(fmi2Component c,
    const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[], size_t nz,
    const fmi2Real dv[], fmi2Real dz[]))
UNSUPPORTED(fmi2Status fmi2SetRealInputDerivatives(fmi2Component c,
    const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]))
UNSUPPORTED(fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c,
    const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]))
UNSUPPORTED(fmi2Status fmi2CancelStep(fmi2Component c))
UNSUPPORTED(fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v))
UNSUPPORTED(fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s,
                                            fmi2Integer *v))
UNSUPPORTED(fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s,
                                           fmi2String *v))

/* -- model exchange ------------------------------------------------------------------------ */
fmi2Status fmi2EnterEventMode(fmi2Component c) { CHECK(); IN->mode = MODE_EVENT; return fmi2OK; }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *ei) {
    CHECK();
    core_event_update(IN);
    ei->newDiscreteStatesNeeded = fmi2False;
    ei->terminateSimulation = IN->terminate;
    ei->nominalsOfContinuousStatesChanged = fmi2False;
    ei->valuesOfContinuousStatesChanged = fmi2True;
    ei->nextEventTimeDefined = IN->has_next_event;
    ei->nextEventTime = IN->next_event;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    CHECK();
    IN->mode = MODE_CONT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetPrior,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminate) {
    (void)noSetPrior;
    CHECK();
    *enterEventMode = fmi2False;
    *terminate = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { CHECK(); IN->time = t; return fmi2OK; }

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    CHECK();
    return (fmi2Status)core_me_array(IN, 'X', (double *)x, nx);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    CHECK();
    return (fmi2Status)core_me_array(IN, 'x', x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    CHECK();
    return (fmi2Status)core_me_array(IN, 'd', dx, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    CHECK();
    return (fmi2Status)core_me_array(IN, 'z', z, nz);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    CHECK();
    return (fmi2Status)core_me_array(IN, 'n', x, nx);
}

/* -- co-simulation ------------------------------------------------------------------------- */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    (void)noSetPrior;
    CHECK();
    if (((I2 *)c)->terminated) {
        core_logf(IN, 3, "fmi2DoStep: the simulation was terminated at t = %g", IN->time);
        return fmi2Error;
    }
    if (fabs(t - IN->time) > 1e-9 * fmax(1.0, fabs(t))) {
        core_logf(IN, 3, "fmi2DoStep: currentCommunicationPoint %g is not the FMU's time %g",
                  t, IN->time);
        return fmi2Error;
    }
    if (core_do_step(IN, t + h) == 1) {
        ((I2 *)c)->terminated = 1;
        return fmi2Discard; /* with fmi2Terminated = true (section 4.2.3) */
    }
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    CHECK();
    if (s != fmi2LastSuccessfulTime) return fmi2Error;
    *v = IN->last_successful;
    return fmi2OK;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    CHECK();
    if (s != fmi2Terminated) return fmi2Error;
    *v = ((I2 *)c)->terminated;
    return fmi2OK;
}
