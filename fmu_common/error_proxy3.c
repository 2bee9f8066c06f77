/*
 * error_proxy3.c - FMI 3.0 co-simulation proxy around pythonfmu3's export library.
 *
 * The FMI 3.0 counterpart of error_proxy.c: the FMU's binary loads pythonfmu3's library
 * (next to itself, file name INNER_NAME), starts the FMU's Python first in a host that is not
 * Python (python_boot.c: no LD_PRELOAD or PYTHONHOME needed), forwards every call, and
 * returns fmi3Error from any call during which the slave logged an error (pythonfmu3 returns
 * fmi3OK from a setter or an initialisation whose Python logged a rejected value). Logging
 * stays on in the inner library; the host gets warnings and errors always, other messages
 * when it enabled logging. The forwarders of the other functions are generated at build time
 * from fmi3FunctionTypes.h (fmu_common/fmi3_forwarders.py) and included below.
 *
 * Built by fmu_common/build.py with: gcc -shared -fPIC -O2 -I<fmpy/c-code> -I<Python.h>
 * -I<generated> -DINNER_NAME=... error_proxy3.c proxy_common.c python_boot.c -ldl
 */
#define _GNU_SOURCE
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "proxy_common.h"

#ifndef INNER_NAME
#error "define INNER_NAME, the file name of the wrapped pythonfmu3 library"
#endif

typedef struct {
    fmi3Instance inner;
    fmi3InstanceEnvironment hostEnv;
    fmi3LogMessageCallback hostLog;
    int hostLogging;
    int errorLogged;
} Proxy3;

static void proxyLog3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    Proxy3 *p = (Proxy3 *)env;
    if (!p) return;
    if (status == fmi3Error || status == fmi3Fatal) p->errorLogged = 1;
    if (!p->hostLog) return;
    if (p->hostLogging || status == fmi3Error || status == fmi3Fatal || status == fmi3Warning) {
        char *esc = escape_percent(message);
        if (!esc) return;
        p->hostLog(p->hostEnv, status, category ? category : "logAll", esc);
        free(esc);
    }
}

static fmi3Status fix3(Proxy3 *p, fmi3Status s) {
    if (p->errorLogged && s < fmi3Error) s = fmi3Error;
    p->errorLogged = 0;
    return s;
}

#define P3 ((Proxy3 *)instance)
#define FWD3(name, ...)                                             \
    do {                                                            \
        if (!instance) return fmi3Error;                            \
        name##TYPE *f = (name##TYPE *)sym(#name);                   \
        if (!f) return fmi3Error;                                   \
        P3->errorLogged = 0;                                        \
        return fix3(P3, f(P3->inner, ##__VA_ARGS__));               \
    } while (0)

static void fatal3(fmi3InstanceEnvironment env, fmi3LogMessageCallback log, const char *msg) {
    char *esc = escape_percent(msg);
    if (log && esc)
        log(env, fmi3Fatal, "logStatusFatal", esc);
    else
        fprintf(stderr, "railtrack FMU: %s\n", msg);
    free(esc);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    char resources[4096], err[8192], path[4200];
    if (resource_path(resourcePath, resources, sizeof(resources), err, sizeof(err)) != 0 ||
        railtrack_python_boot(resources, err, sizeof(err)) != 0) {
        fatal3(instanceEnvironment, logMessage, err);
        return NULL;
    }
    if (!load_inner()) {
        fatal3(instanceEnvironment, logMessage, load_error);
        return NULL;
    }
    fmi3InstantiateCoSimulationTYPE *f = (fmi3InstantiateCoSimulationTYPE *)sym("fmi3InstantiateCoSimulation");
    if (!f) {
        fatal3(instanceEnvironment, logMessage, "the wrapped pythonfmu3 library " INNER_NAME " has no fmi3InstantiateCoSimulation");
        return NULL;
    }
    snprintf(path, sizeof(path), "%s/", resources);
    Proxy3 *p = (Proxy3 *)calloc(1, sizeof(Proxy3));
    if (!p) return NULL;
    p->hostEnv = instanceEnvironment;
    p->hostLog = logMessage;
    p->hostLogging = loggingOn ? 1 : 0;
    p->inner = f(instanceName, instantiationToken, path, visible, fmi3True, eventModeUsed, earlyReturnAllowed,
                 requiredIntermediateVariables, nRequiredIntermediateVariables, p, proxyLog3, intermediateUpdate);
    if (!p->inner) {
        free(p);
        return NULL;
    }
    p->errorLogged = 0;
    return p;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    fatal3(instanceEnvironment, logMessage, "this FMU is co-simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    fatal3(instanceEnvironment, logMessage, "this FMU is co-simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    if (!instance) return;
    fmi3FreeInstanceTYPE *f = (fmi3FreeInstanceTYPE *)sym("fmi3FreeInstance");
    if (f) f(P3->inner);
    free(instance);
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    if (!instance) return fmi3Error;
    P3->hostLogging = loggingOn ? 1 : 0;
    return fmi3OK; /* the inner library keeps logging everything; the proxy filters */
}

#include "fmi3_forwarders.inc"
