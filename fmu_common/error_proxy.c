/*
 * error_proxy.c - FMI 2.0 co-simulation proxy around the pythonfmu export library.
 *
 * pythonfmu 0.7.0 has no way for Python code to return fmi2Error: an exception becomes
 * fmi2Fatal and destroys the Python instance. Our slaves (fmu_common/slave.py) therefore
 * never raise; they log a message with status fmi2Error instead. This proxy is the
 * FMU's binary: it loads the original pythonfmu library (next to itself, file name
 * given by INNER_NAME), forwards every call, watches the log callback, and returns
 * fmi2Error from any call during which an error was logged. It also always enables
 * logging in the inner library (so errors are never filtered) and forwards non-error
 * messages to the host only when the host enabled logging.
 *
 * Before the first instance it starts the FMU's Python itself (python_boot.c), so that a
 * host needs no LD_PRELOAD or PYTHONHOME; it accepts fmuResourceLocation as a file: URI in
 * every valid form (file:/p, file:///p, file://localhost/p; any percent-encoding) or a plain
 * path, and hands pythonfmu a decoded path; it pins itself and pythonfmu's library in the
 * process (RTLD_NODELETE) and releases pythonfmu's interpreter handle in an exit handler that
 * runs before that library's own destructors (which otherwise use it after it was freed).
 *
 * Built by fmu_common/build.py with: gcc -shared -fPIC -O2 -I<fmpy/c-code> -I<Python.h>
 * -DINNER_NAME=... error_proxy.c proxy_common.c python_boot.c -ldl
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <libgen.h>
#include <strings.h>
#include <unistd.h>

#include "fmi2Functions.h"

#ifndef INNER_NAME
#error "define INNER_NAME, the file name of the wrapped pythonfmu library"
#endif

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions host;     /* the host's callbacks */
    fmi2CallbackFunctions mine;     /* what the inner library sees */
    int hostLogging;
    int errorLogged;
} Proxy;

#include "proxy_common.h"

static void fatal(const fmi2CallbackFunctions *functions, fmi2String instanceName, const char *msg) {
    char *esc = escape_percent(msg);
    if (functions && functions->logger && esc)
        functions->logger(functions->componentEnvironment, instanceName, fmi2Fatal, "logStatusFatal", esc);
    else
        fprintf(stderr, "%s: %s\n", instanceName ? instanceName : "railtrack FMU", msg);
    free(esc);
}

static void proxyLogger(fmi2ComponentEnvironment env, fmi2String instanceName, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    Proxy *p = (Proxy *)env;
    if (!p) return;
    if (status == fmi2Error || status == fmi2Fatal) p->errorLogged = 1;
    if (!p->host.logger) return;
    if (p->hostLogging || status == fmi2Error || status == fmi2Fatal || status == fmi2Warning) {
        char *esc = escape_percent(message);
        if (!esc) return;
        p->host.logger(p->host.componentEnvironment, instanceName, status,
                       category ? category : "logAll", esc);
        free(esc);
    }
}

static fmi2Status fix(Proxy *p, fmi2Status s) {
    if (p->errorLogged && s < fmi2Error) s = fmi2Error;
    p->errorLogged = 0;
    return s;
}

#define P ((Proxy *)c)
#define FWD(name, ...)                                              \
    do {                                                            \
        if (!c) return fmi2Error;                                   \
        name##TYPE *f = (name##TYPE *)sym(#name);                   \
        if (!f) return fmi2Error;                                   \
        P->errorLogged = 0;                                         \
        return fix(P, f(P->inner, ##__VA_ARGS__));                   \
    } while (0)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    char resources[4096], err[8192], uri[4200];
    if (resource_path(fmuResourceLocation, resources, sizeof(resources), err, sizeof(err)) != 0 ||
        railtrack_python_boot(resources, err, sizeof(err)) != 0) {
        fatal(functions, instanceName, err);
        return NULL;
    }
    if (!load_inner()) {
        fatal(functions, instanceName, load_error);
        return NULL;
    }
    fmi2InstantiateTYPE *f = (fmi2InstantiateTYPE *)sym("fmi2Instantiate");
    if (!f) {
        fatal(functions, instanceName, "the wrapped pythonfmu library " INNER_NAME " has no fmi2Instantiate");
        return NULL;
    }
    snprintf(uri, sizeof(uri), "file://%s", resources); /* pythonfmu strips "file://" and nothing else */
    Proxy *p = (Proxy *)calloc(1, sizeof(Proxy));
    if (!p) return NULL;
    if (functions) p->host = *functions;
    p->mine = p->host;
    p->mine.logger = proxyLogger;
    p->mine.componentEnvironment = p;
    p->hostLogging = loggingOn ? 1 : 0;
    p->inner = f(instanceName, fmuType, fmuGUID, uri, &p->mine, visible, fmi2True);
    if (!p->inner) {
        free(p);
        return NULL;
    }
    p->errorLogged = 0;
    return p;
}

void fmi2FreeInstance(fmi2Component c) {
    if (!c) return;
    fmi2FreeInstanceTYPE *f = (fmi2FreeInstanceTYPE *)sym("fmi2FreeInstance");
    if (f) f(P->inner);
    free(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    if (!c) return fmi2Error;
    P->hostLogging = loggingOn ? 1 : 0;
    return fmi2OK; /* the inner library keeps logging everything; we filter */
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    FWD(fmi2SetupExperiment, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { FWD(fmi2EnterInitializationMode); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { FWD(fmi2ExitInitializationMode); }
fmi2Status fmi2Terminate(fmi2Component c) { FWD(fmi2Terminate); }
fmi2Status fmi2Reset(fmi2Component c) { FWD(fmi2Reset); }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    FWD(fmi2GetReal, vr, nvr, value);
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    FWD(fmi2GetInteger, vr, nvr, value);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    FWD(fmi2GetBoolean, vr, nvr, value);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    FWD(fmi2GetString, vr, nvr, value);
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    FWD(fmi2SetReal, vr, nvr, value);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    FWD(fmi2SetInteger, vr, nvr, value);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    FWD(fmi2SetBoolean, vr, nvr, value);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    FWD(fmi2SetString, vr, nvr, value);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) { FWD(fmi2GetFMUstate, state); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) { FWD(fmi2SetFMUstate, state); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) { FWD(fmi2FreeFMUstate, state); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    FWD(fmi2SerializedFMUstateSize, state, size);
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    FWD(fmi2SerializeFMUstate, state, bytes, size);
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    FWD(fmi2DeSerializeFMUstate, bytes, size, state);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    FWD(fmi2GetDirectionalDerivative, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown);
}
/* Input derivatives (canInterpolateInputs): pythonfmu has no such function, so the FMU
   declares for each interpolable input u an ordinary input du (its first time derivative,
   e.g. load[j].force_rate for load[j].force); DERIV_PAIRS = {vr(u), vr(du)}, ... is compiled
   in from the variable table. Order 1 sets du through fmi2SetReal; higher orders are
   accepted and ignored with a warning (the FMU interpolates linearly); an input without a
   derivative is an error. */
#ifdef DERIV_PAIRS
static const fmi2ValueReference deriv_pairs[DERIV_N][2] = {DERIV_PAIRS};
#endif

static void proxyMessage(Proxy *p, fmi2Status status, const char *category, const char *msg) {
    if (p->host.logger) p->host.logger(p->host.componentEnvironment, "railtrack", status, category, msg);
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    if (!c) return fmi2Error;
    fmi2Status worst = fmi2OK;
    for (size_t i = 0; i < nvr; i++) {
        long target = -1;
#ifdef DERIV_PAIRS
        for (int k = 0; k < DERIV_N; k++)
            if (deriv_pairs[k][0] == vr[i]) target = (long)deriv_pairs[k][1];
#endif
        char msg[200];
        if (target < 0 || order[i] < 1) {
            snprintf(msg, sizeof(msg), "fmi2SetRealInputDerivatives: value reference %u (order %d) is not an "
                     "input with a derivative (see canInterpolateInputs and the *_rate/speed inputs)",
                     (unsigned)vr[i], (int)order[i]);
            proxyMessage(P, fmi2Error, "logStatusError", msg);
            worst = fmi2Error;
            continue;
        }
        if (order[i] > 1) {
            snprintf(msg, sizeof(msg), "fmi2SetRealInputDerivatives: order %d of value reference %u ignored "
                     "(inputs are interpolated linearly)", (int)order[i], (unsigned)vr[i]);
            proxyMessage(P, fmi2Warning, "logStatusWarning", msg);
            if (worst < fmi2Warning) worst = fmi2Warning;
            continue;
        }
        fmi2ValueReference dvr = (fmi2ValueReference)target;
        fmi2Status s = fmi2SetReal(c, &dvr, 1, &value[i]);
        if (s > worst) worst = s;
    }
    return worst;
}
#ifdef DERIV_PAIRS
/* What this binary implements beyond pythonfmu's library, as exported names that a binary
   check reads with nm/objdump (fmu_common/binaries.py): the stock library exports every FMI
   function, stubs included. */
const char railtrackImplements_fmi2SetRealInputDerivatives[] = "order 1";
#endif
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    FWD(fmi2GetRealOutputDerivatives, vr, nvr, order, value);
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    FWD(fmi2DoStep, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint);
}
fmi2Status fmi2CancelStep(fmi2Component c) { FWD(fmi2CancelStep); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) { FWD(fmi2GetStatus, s, value); }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    FWD(fmi2GetRealStatus, s, value);
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    FWD(fmi2GetIntegerStatus, s, value);
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    FWD(fmi2GetBooleanStatus, s, value);
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    FWD(fmi2GetStringStatus, s, value);
}
