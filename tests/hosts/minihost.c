/*
 * minihost.c - a minimal FMI 2.0 co-simulation host in C, for what fmusim cannot do:
 * several FMUs in one process and repeated load/unload.
 *
 * Usage: minihost [-n STEPS] [-h STEP] [-r CYCLES] [-S] [-u FORM] [-s NAME=VALUE]... DIR...
 *   DIR      an extracted FMU (modelDescription.xml, binaries/linux64/<id>.so, resources/)
 *   -n -h    doSteps per cycle (default 10) and their size [s] (default 1e-5)
 *   -r       cycles of dlopen, instantiate, initialise, step, free, dlclose (default 1)
 *   -S       sequential: one FMU at a time (default: all loaded and stepped together)
 *   -u FORM  fmuResourceLocation form: 3 file:///p (default), 1 file:/p, L file://localhost/p,
 *            P file:///p with every byte outside [A-Za-z0-9/._-] percent-encoded
 *   -s       a Real start value, set in every FMU that has the variable
 * Prints "<dir>: <output>=<value>" for every Real output after the last step of each cycle
 * and the FMUs' log messages on stderr. Exit code 0 if every call returned fmi2OK, 1 if a call
 * failed (the message says which), 2 on bad usage.
 * Build: gcc -O1 -I<fmpy>/c-code minihost.c -o minihost -ldl
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAXF 8
#define MAXV 4096
#define MAXSET 64

typedef struct {
    const char *dir;
    char id[256], guid[256];
    char *names[MAXV];
    fmi2ValueReference vr[MAXV];
    int output[MAXV], nv;
    void *lib;
    fmi2Component c;
} Fmu;

static char *set_name[MAXSET];
static double set_value[MAXSET];
static int nset = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list ap;
    va_start(ap, message);
    fprintf(stderr, "[%s|%d|%s] ", name ? name : "?", (int)status, category ? category : "");
    vfprintf(stderr, message, ap);
    fputc('\n', stderr);
    va_end(ap);
}

static char *slurp(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *b = malloc((size_t)n + 1);
    if (b && fread(b, 1, (size_t)n, f) != (size_t)n) n = 0;
    if (b) b[n] = 0;
    fclose(f);
    return b;
}

/* value of attribute key="..." inside [p, end) */
static int attr(const char *p, const char *end, const char *key, char *out, size_t n) {
    char pat[64];
    snprintf(pat, sizeof(pat), " %s=\"", key);
    const char *a = strstr(p, pat);
    if (!a || a >= end) return -1;
    a += strlen(pat);
    const char *e = strchr(a, '"');
    size_t k = (size_t)(e - a) < n - 1 ? (size_t)(e - a) : n - 1;
    memcpy(out, a, k);
    out[k] = 0;
    return 0;
}

static int read_md(Fmu *f) {
    char path[4096];
    snprintf(path, sizeof(path), "%s/modelDescription.xml", f->dir);
    char *xml = slurp(path);
    if (!xml) return -1;
    char *cs = strstr(xml, "<CoSimulation");
    if (!cs || attr(cs, cs + strlen(cs), "modelIdentifier", f->id, sizeof(f->id))) return -1;
    if (attr(xml, xml + strlen(xml), "guid", f->guid, sizeof(f->guid))) return -1;
    f->nv = 0;
    for (char *p = strstr(xml, "<ScalarVariable"); p && f->nv < MAXV; p = strstr(p + 1, "<ScalarVariable")) {
        char *end = strstr(p, "</ScalarVariable>");
        if (!end) break;
        char name[512], vr[32], caus[32] = "local";
        if (!strstr(p, "<Real") || strstr(p, "<Real") > end) continue;
        if (attr(p, end, "name", name, sizeof(name)) || attr(p, end, "valueReference", vr, sizeof(vr))) continue;
        attr(p, end, "causality", caus, sizeof(caus));
        f->names[f->nv] = strdup(name);
        f->vr[f->nv] = (fmi2ValueReference)strtoul(vr, NULL, 10);
        f->output[f->nv++] = !strcmp(caus, "output");
    }
    free(xml);
    return 0;
}

static void uri_of(const char *dir, char form, char *out, size_t n) {
    char abs[4096];
    if (!realpath(dir, abs)) snprintf(abs, sizeof(abs), "%s", dir);
    strncat(abs, "/resources", sizeof(abs) - strlen(abs) - 1);
    if (form == '1') snprintf(out, n, "file:%s", abs);
    else if (form == 'L') snprintf(out, n, "file://localhost%s", abs);
    else if (form == 'P') {
        size_t k = (size_t)snprintf(out, n, "file://");
        for (const unsigned char *p = (const unsigned char *)abs; *p && k + 4 < n; p++) {
            if ((*p >= 'a' && *p <= 'z') || (*p >= 'A' && *p <= 'Z') || (*p >= '0' && *p <= '9') || strchr("/._-", *p))
                out[k++] = (char)*p;
            else k += (size_t)snprintf(out + k, n - k, "%%%02X", *p);
        }
        out[k] = 0;
    } else snprintf(out, n, "file://%s", abs);
}

#define CALL(f, what, expr)                                                            \
    do {                                                                               \
        fmi2Status s_ = (expr);                                                        \
        if (s_ != fmi2OK) {                                                            \
            fprintf(stderr, "minihost: %s: %s returned %d\n", (f)->dir, what, (int)s_); \
            return -1;                                                                 \
        }                                                                              \
    } while (0)

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static int load(Fmu *f, char form) {
    char path[4096], uri[16384];
    snprintf(path, sizeof(path), "%s/binaries/linux64/%s.so", f->dir, f->id);
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) {
        fprintf(stderr, "minihost: %s: dlopen: %s\n", f->dir, dlerror());
        return -1;
    }
    fmi2InstantiateTYPE *inst = (fmi2InstantiateTYPE *)dlsym(f->lib, "fmi2Instantiate");
    uri_of(f->dir, form, uri, sizeof(uri));
    f->c = inst ? inst(f->id, fmi2CoSimulation, f->guid, uri, &callbacks, fmi2False, fmi2False) : NULL;
    if (!f->c) {
        fprintf(stderr, "minihost: %s: fmi2Instantiate returned NULL\n", f->dir);
        return -1;
    }
    return 0;
}

#define FN(f, name) ((name##TYPE *)dlsym((f)->lib, #name))

static int init(Fmu *f) {
    CALL(f, "fmi2SetupExperiment", FN(f, fmi2SetupExperiment)(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CALL(f, "fmi2EnterInitializationMode", FN(f, fmi2EnterInitializationMode)(f->c));
    for (int k = 0; k < nset; k++)
        for (int i = 0; i < f->nv; i++)
            if (!strcmp(f->names[i], set_name[k]))
                CALL(f, "fmi2SetReal", FN(f, fmi2SetReal)(f->c, &f->vr[i], 1, &set_value[k]));
    CALL(f, "fmi2ExitInitializationMode", FN(f, fmi2ExitInitializationMode)(f->c));
    return 0;
}

static int step(Fmu *f, double t, double h) {
    CALL(f, "fmi2DoStep", FN(f, fmi2DoStep)(f->c, t, h, fmi2True));
    return 0;
}

static int report(Fmu *f) {
    for (int i = 0; i < f->nv; i++) {
        if (!f->output[i]) continue;
        double v;
        CALL(f, "fmi2GetReal", FN(f, fmi2GetReal)(f->c, &f->vr[i], 1, &v));
        printf("%s: %s=%.17g\n", f->dir, f->names[i], v);
    }
    return 0;
}

static void unload(Fmu *f) {
    if (f->c) {
        FN(f, fmi2Terminate)(f->c);
        FN(f, fmi2FreeInstance)(f->c);
        f->c = NULL;
    }
    if (f->lib) dlclose(f->lib);
    f->lib = NULL;
}

static int cycle(Fmu *fs, int nf, int steps, double h, char form) {
    int rc = 0;
    for (int i = 0; i < nf && !rc; i++) rc = load(&fs[i], form) || init(&fs[i]);
    for (int k = 0; k < steps && !rc; k++)
        for (int i = 0; i < nf && !rc; i++) rc = step(&fs[i], k * h, h);
    for (int i = 0; i < nf && !rc; i++) rc = report(&fs[i]);
    for (int i = 0; i < nf; i++) unload(&fs[i]);
    return rc ? 1 : 0;
}

int main(int argc, char **argv) {
    static Fmu fs[MAXF];
    int nf = 0, steps = 10, cycles = 1, sequential = 0;
    double h = 1e-5;
    char form = '3';
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "-n") && i + 1 < argc) steps = atoi(argv[++i]);
        else if (!strcmp(a, "-h") && i + 1 < argc) h = atof(argv[++i]);
        else if (!strcmp(a, "-r") && i + 1 < argc) cycles = atoi(argv[++i]);
        else if (!strcmp(a, "-u") && i + 1 < argc) form = argv[++i][0];
        else if (!strcmp(a, "-S")) sequential = 1;
        else if (!strcmp(a, "-s") && i + 1 < argc && nset < MAXSET) {
            char *eq = strchr(argv[++i], '=');
            if (!eq) return 2;
            *eq = 0;
            set_name[nset] = argv[i];
            set_value[nset++] = atof(eq + 1);
        } else if (a[0] != '-' && nf < MAXF) {
            fs[nf].dir = a;
            if (read_md(&fs[nf])) {
                fprintf(stderr, "minihost: %s: cannot read modelDescription.xml\n", a);
                return 2;
            }
            nf++;
        } else {
            fprintf(stderr, "usage: minihost [-n STEPS] [-h STEP] [-r CYCLES] [-S] [-u 3|1|L|P] [-s NAME=VALUE] DIR...\n");
            return 2;
        }
    }
    int rc = 0;
    for (int r = 0; r < cycles; r++) {
        if (sequential)
            for (int i = 0; i < nf; i++) rc |= cycle(&fs[i], 1, steps, h, form);
        else
            rc |= cycle(fs, nf, steps, h, form);
    }
    return rc;
}
