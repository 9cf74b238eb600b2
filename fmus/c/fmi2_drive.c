/* fmi2_drive: a plain-C FMI 2.0 co-simulation importer, no Python anywhere. It loads an FMU's
 * binary with dlopen, sets parameters, then steps with inputs read from stdin and prints the
 * outputs and the CPU time per step. exocosim uses it to show that its C FMUs (the signal
 * blocks, the native plants) load and run in a C tool, and to time them without Python's
 * call overhead (benchmarks/bench_wrist_plant.py, tests/fmus/test_wrist_native_fmu.py).
 *
 *   cc -std=c99 -O2 -I<fmi2 headers> -o fmi2_drive fmi2_drive.c -ldl
 *   fmi2_drive LIB GUID H STEPS IN_VRS OUT_VRS [PRINT_EVERY] [vr=value ...] < inputs.txt
 *
 * IN_VRS and OUT_VRS are comma-separated value references ("-" for none); inputs.txt holds
 * one row of len(IN_VRS) numbers per step (the last row is repeated when the file is
 * shorter); parameters are Reals (vr=value). Every PRINT_EVERY steps (default 0: only after
 * the last) the outputs are printed as "t y1 y2 ...", then "cpu_us_per_step X", measured over
 * the stepping loop (set the inputs, doStep, get the outputs) with the inputs already in
 * memory. Exit status 1 with a message on any FMI error.
 */
#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    (void)category;
    fprintf(stderr, "[%s, status %d] %s\n", name, (int)status, message);
}

static int parse_vrs(const char *text, fmi2ValueReference *out, int max) {
    if (strcmp(text, "-") == 0) return 0;
    int n = 0;
    const char *p = text;
    while (*p && n < max) {
        out[n++] = (fmi2ValueReference)strtoul(p, (char **)&p, 10);
        if (*p == ',') p++;
    }
    return n;
}

static double cpu_seconds(void) {
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

#define LOAD(type, name)                                          \
    type *name = (type *)dlsym(lib, #name);                       \
    if (name == NULL) {                                           \
        fprintf(stderr, "fmi2_drive: %s is not exported\n", #name); \
        return 1;                                                 \
    }

int main(int argc, char **argv) {
    if (argc < 7) {
        fprintf(stderr, "usage: fmi2_drive LIB GUID H STEPS IN_VRS OUT_VRS [PRINT_EVERY] "
                        "[vr=value ...] < inputs\n");
        return 1;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "fmi2_drive: %s\n", dlerror());
        return 1;
    }
    LOAD(fmi2InstantiateTYPE, fmi2Instantiate)
    LOAD(fmi2SetupExperimentTYPE, fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode)
    LOAD(fmi2DoStepTYPE, fmi2DoStep)
    LOAD(fmi2SetRealTYPE, fmi2SetReal)
    LOAD(fmi2GetRealTYPE, fmi2GetReal)
    LOAD(fmi2FreeInstanceTYPE, fmi2FreeInstance)
    double h = atof(argv[3]);
    long steps = atol(argv[4]);
    fmi2ValueReference in_vr[256], out_vr[256];
    int n_in = parse_vrs(argv[5], in_vr, 256), n_out = parse_vrs(argv[6], out_vr, 256);
    int first_param = 7;
    long every = 0;
    if (argc > 7 && strchr(argv[7], '=') == NULL) {
        every = atol(argv[7]);
        first_param = 8;
    }
    double *rows = (double *)calloc((size_t)(steps * (n_in > 0 ? n_in : 1)), sizeof(double));
    double y[256];
    if (rows == NULL) return 1;
    long have = 0;
    for (long k = 0; k < steps && n_in > 0; k++, have++) {
        int ok = 1;
        for (int i = 0; i < n_in && ok; i++) ok = scanf("%lf", &rows[k * n_in + i]) == 1;
        if (!ok) break;
    }
    for (long k = have; k < steps && have > 0; k++)
        memcpy(&rows[k * n_in], &rows[(have - 1) * n_in], (size_t)n_in * sizeof(double));
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("drive", fmi2CoSimulation, argv[2], "", &cb, fmi2False,
                                      fmi2False);
    if (c == NULL) {
        fprintf(stderr, "fmi2_drive: fmi2Instantiate failed\n");
        return 1;
    }
    if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK) return 1;
    for (int i = first_param; i < argc; i++) {
        fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
        fmi2Real value = atof(strchr(argv[i], '=') + 1);
        if (fmi2SetReal(c, &vr, 1, &value) != fmi2OK) return 1;
    }
    if (fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK)
        return 1;
    double t0 = cpu_seconds();
    for (long k = 0; k < steps; k++) {
        if (n_in > 0 && fmi2SetReal(c, in_vr, (size_t)n_in, &rows[k * n_in]) != fmi2OK) return 1;
        if (fmi2DoStep(c, (double)k * h, h, fmi2True) != fmi2OK) {
            fprintf(stderr, "fmi2_drive: fmi2DoStep failed at t = %g s\n", (double)k * h);
            return 1;
        }
        if (n_out > 0 && fmi2GetReal(c, out_vr, (size_t)n_out, y) != fmi2OK) return 1;
        if ((every > 0 && (k + 1) % every == 0) || (every == 0 && k == steps - 1)) {
            printf("%.17g", (double)(k + 1) * h);
            for (int i = 0; i < n_out; i++) printf(" %.17g", y[i]);
            printf("\n");
        }
    }
    double cpu = cpu_seconds() - t0;
    printf("cpu_us_per_step %.6f\n", 1e6 * cpu / (double)steps);
    fmi2FreeInstance(c);
    free(rows);
    return 0;
}
