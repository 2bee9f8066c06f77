/*
 * proxy_common.c - what the FMI 2.0 and FMI 3.0 proxies around pythonfmu's libraries share:
 * loading the wrapped library next to the FMU's binary (pinned in the process, its interpreter
 * handle released first at exit), resolving its functions, turning fmuResourceLocation (FMI
 * 2.0: a file: URI in any valid form) or resourcePath (FMI 3.0: a path) into a local path, and
 * escaping messages for printf-style hosts. See error_proxy.c and error_proxy3.c.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <libgen.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>

#include "proxy_common.h"

#ifndef INNER_NAME
#error "define INNER_NAME, the file name of the wrapped pythonfmu library"
#endif

static void *inner_lib = NULL;
char load_error[8192];


/* pythonfmu's library destroys its interpreter handle (a static shared_ptr) in an exit
   handler and then releases it again from its library destructor, after it was freed.
   Releasing it here first (this handler is registered after that library was loaded, so it
   runs before its handlers) leaves nothing for the destructor to free twice. */
static void release_pythonfmu(void) {
    if (!inner_lib) return;
    void (*fin)(void) = (void (*)(void))dlsym(inner_lib, "finalizePythonInterpreter");
    if (fin) fin();
}

void *load_inner(void) {
    if (inner_lib) return inner_lib;
    Dl_info info;
    char path[4096];
    if (!dladdr((void *)&load_inner, &info) || !info.dli_fname) {
        snprintf(load_error, sizeof(load_error), "cannot locate the FMU's binary");
        return NULL;
    }
    dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE); /* pin: the exit handler stays valid */
    strncpy(path, info.dli_fname, sizeof(path) - 1);
    path[sizeof(path) - 1] = 0;
    char *dir = dirname(path);
    char full[4200];
    snprintf(full, sizeof(full), "%s/%s", dir, INNER_NAME);
    inner_lib = dlopen(full, RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE);
    if (!inner_lib) {
        snprintf(load_error, sizeof(load_error), "cannot load the wrapped pythonfmu library %s: %s", full, dlerror());
        return NULL;
    }
    atexit(release_pythonfmu);
    return inner_lib;
}

void *sym(const char *name) {
    if (!inner_lib) return NULL;
    return dlsym(inner_lib, name);
}

static int hexval(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* fmuResourceLocation -> a local path (RFC 8089 file URI: file:/p, file:///p,
   file://localhost/p, percent-encoded bytes; a plain absolute path is accepted too).
   Returns 0, or -1 with a message in err. */
int resource_path(const char *uri, char *out, size_t n, char *err, size_t errn) {
    if (!uri || !*uri) {
        snprintf(err, errn, "fmuResourceLocation is empty: the FMU needs its resources folder");
        return -1;
    }
    const char *p = uri;
    if (!strncasecmp(p, "file:", 5)) {
        p += 5;
        if (p[0] == '/' && p[1] == '/') {
            p += 2;
            const char *slash = strchr(p, '/');
            size_t alen = slash ? (size_t)(slash - p) : strlen(p);
            if (alen && !(alen == 9 && !strncasecmp(p, "localhost", 9))) {
                snprintf(err, errn, "fmuResourceLocation %s names the host \"%.*s\": only local files "
                         "(file:/path, file:///path, file://localhost/path) are supported", uri, (int)alen, p);
                return -1;
            }
            p += alen;
        }
    } else if (strstr(uri, "://")) {
        snprintf(err, errn, "fmuResourceLocation %s is not a file: URI", uri);
        return -1;
    }
    if (*p != '/') {
        snprintf(err, errn, "fmuResourceLocation %s is not an absolute file: URI", uri);
        return -1;
    }
    size_t k = 0;
    for (; *p; p++) {
        int c = (unsigned char)*p;
        int hi = c == '%' ? hexval(p[1]) : -1, lo = hi < 0 ? -1 : hexval(p[2]);
        if (hi >= 0 && lo >= 0) {
            c = hi * 16 + lo;
            p += 2;
        } else /* a '%' without two hex digits is taken as it is (hosts that do not encode paths) */ if (c == '?' || c == '#') {
            break; /* query and fragment are not part of the path */
        }
        if (c == 0 || k + 1 >= n) {
            snprintf(err, errn, "fmuResourceLocation %s decodes to an invalid or too long path", uri);
            return -1;
        }
        out[k++] = (char)c;
    }
    while (k > 1 && out[k - 1] == '/') k--;
    out[k] = 0;
    char check[4200];
    snprintf(check, sizeof(check), "%s/slavemodule.txt", out);
    if (access(check, R_OK) != 0) {
        snprintf(err, errn, "fmuResourceLocation %s is the path %s, which is not this FMU's resources folder "
                 "(no slavemodule.txt there)", uri, out);
        return -1;
    }
    if (strstr(out, "%20")) {
        snprintf(err, errn, "the resources path %s contains the text \"%%20\", which pythonfmu's library "
                 "would read as a space: extract the FMU elsewhere", out);
        return -1;
    }
    return 0;
}

/* msg with every '%' doubled (malloc'ed): the message is passed as the logger's format string
   (hosts written in Python cannot read varargs), so printf-style hosts print it verbatim. */
char *escape_percent(const char *message) {
    const char *msg = message ? message : "";
    size_t n = strlen(msg), extra = 0;
    for (size_t i = 0; i < n; i++) extra += msg[i] == '%';
    char *esc = (char *)malloc(n + extra + 1);
    if (!esc) return NULL;
    for (size_t i = 0, k = 0; i <= n; i++) {
        esc[k++] = msg[i];
        if (msg[i] == '%') esc[k++] = '%';
    }
    return esc;
}

