/*
 * python_boot.c - start the embedded Python of a pythonfmu FMU in a host that is not Python.
 *
 * pythonfmu's library needs libpython's symbols already in the process (it is not linked
 * against libpython) and calls Py_Initialize() without a home, so the interpreter takes
 * its prefix from the first python3 on the host's PATH and a wrong PYTHONHOME exits the
 * host. This file, part of the FMU's binary (error_proxy.c), does instead, once per process
 * and before pythonfmu's library is loaded:
 *   1. if the process already runs Python (a Python host), nothing;
 *   2. else it reads the Python settings (python_env.py's key=value lines) from, in order,
 *      the interpreter named by RAILTRACK_PYTHON (run with the FMU's python_env.py),
 *      resources/railtrack_python.txt (written at build time), python3 on PATH;
 *   3. loads that libpython with RTLD_GLOBAL | RTLD_NODELETE, checks its version against
 *      the headers this file was compiled with (PyConfig's layout depends on it), starts it
 *      with PyConfig (home, executable, no signal handlers; a failure is returned, never
 *      an exit), adds the recorded site directories, checks that numpy imports, and
 *      releases the GIL.
 * Python is never finalised: numpy and scipy do not support a second initialisation, and
 * their extension modules' static destructors run before a finaliser at exit could
 * (the crashes at exit came from Py_Finalize in pythonfmu's library destructor).
 *
 * Every failure writes a one-paragraph message saying what was looked for and how to
 * set it; the proxy returns it through the host's logger and fmi2Instantiate returns NULL.
 */
#define _GNU_SOURCE
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#define MAXSITE 16
#define PATHLEN 4096

typedef struct {
    char version[32];
    char executable[PATHLEN];
    char home[PATHLEN];
    char libpython[PATHLEN];
    char site[MAXSITE][PATHLEN];
    int nsite;
    char source[PATHLEN + 64]; /* where the settings came from, for messages */
} Settings;

static int booted = 0;           /* 1: Python is running (ours or the host's) */
static char boot_error[8192];    /* sticky: a failed start cannot be retried in one process */

static int is_file(const char *p) {
    struct stat st;
    return p && *p && stat(p, &st) == 0 && S_ISREG(st.st_mode);
}

static void chomp(char *s) {
    size_t n = strlen(s);
    while (n && (s[n - 1] == '\n' || s[n - 1] == '\r')) s[--n] = 0;
}

static void copy(char *dst, size_t n, const char *src) {
    snprintf(dst, n, "%s", src);
}

/* Parse python_env.py's output. Returns 0 when version and home are present. */
static int parse_settings(const char *text, Settings *s) {
    char line[PATHLEN + 32];
    const char *p = text;
    memset(s->version, 0, sizeof(s->version));
    s->executable[0] = s->home[0] = s->libpython[0] = 0;
    s->nsite = 0;
    while (*p) {
        const char *e = strchr(p, '\n');
        size_t n = e ? (size_t)(e - p) : strlen(p);
        if (n >= sizeof(line)) n = sizeof(line) - 1;
        memcpy(line, p, n);
        line[n] = 0;
        chomp(line);
        p += e ? n + 1 : n;
        char *eq = strchr(line, '=');
        if (!eq) continue;
        *eq = 0;
        const char *v = eq + 1;
        if (!strcmp(line, "version")) copy(s->version, sizeof(s->version), v);
        else if (!strcmp(line, "executable")) copy(s->executable, PATHLEN, v);
        else if (!strcmp(line, "home")) copy(s->home, PATHLEN, v);
        else if (!strcmp(line, "libpython")) copy(s->libpython, PATHLEN, v);
        else if (!strcmp(line, "site") && s->nsite < MAXSITE) copy(s->site[s->nsite++], PATHLEN, v);
    }
    return s->version[0] && s->home[0] ? 0 : -1;
}

static int read_file(const char *path, char *buf, size_t n) {
    FILE *f = fopen(path, "rb");
    if (!f) return -1;
    size_t k = fread(buf, 1, n - 1, f);
    buf[k] = 0;
    fclose(f);
    return 0;
}

/* Run `python script` (no shell) and capture its stdout. */
static int run_python(const char *python, const char *script, char *out, size_t n) {
    int fd[2];
    if (pipe(fd) != 0) return -1;
    pid_t pid = fork();
    if (pid < 0) {
        close(fd[0]);
        close(fd[1]);
        return -1;
    }
    if (pid == 0) {
        dup2(fd[1], 1);
        int devnull = open("/dev/null", O_WRONLY);
        if (devnull >= 0) dup2(devnull, 2);
        close(fd[0]);
        close(fd[1]);
        char *argv[] = {(char *)python, (char *)script, NULL};
        execvp(python, argv);
        _exit(127);
    }
    close(fd[1]);
    size_t k = 0;
    ssize_t r;
    while (k + 1 < n && (r = read(fd[0], out + k, n - 1 - k)) != 0) {
        if (r < 0) {
            if (errno == EINTR) continue;
            break;
        }
        k += (size_t)r;
    }
    out[k] = 0;
    close(fd[0]);
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {}
    return WIFEXITED(status) && WEXITSTATUS(status) == 0 ? 0 : -1;
}

/* Problems of a candidate, "" when it is usable. */
static void check_settings(const Settings *s, char *why, size_t n) {
    char want[32], osfile[PATHLEN + 64], prefix[PATHLEN];
    snprintf(want, sizeof(want), "%d.%d", PY_MAJOR_VERSION, PY_MINOR_VERSION);
    why[0] = 0;
    if (strcmp(s->version, want) != 0) {
        snprintf(why, n, "it is Python %s, this FMU needs Python %s", s->version, want);
        return;
    }
    if (!is_file(s->libpython)) {
        snprintf(why, n, "no shared libpython (\"%s\"; a Python built with --enable-shared, or Debian's "
                 "libpython%s package, has one)", s->libpython, want);
        return;
    }
    copy(prefix, sizeof(prefix), s->home);
    char *colon = strchr(prefix, ':');
    if (colon) *colon = 0;
    snprintf(osfile, sizeof(osfile), "%s/lib/python%s/os.py", prefix, want);
    if (!is_file(osfile)) snprintf(why, n, "its home %s has no standard library (%s)", s->home, osfile);
}

typedef void (*InitConfigF)(PyConfig *);
typedef PyStatus (*SetStrF)(PyConfig *, wchar_t **, const char *);
typedef PyStatus (*InitFromConfigF)(const PyConfig *);
typedef void (*ClearF)(PyConfig *);
typedef int (*StatusExcF)(PyStatus);
typedef int (*RunF)(const char *);
typedef PyThreadState *(*SaveF)(void);
typedef int (*IsInitF)(void);
typedef const char *(*VersionF)(void);

static void hexlify(const char *s, char *out, size_t n) {
    size_t k = 0;
    for (; *s && k + 3 < n; s++, k += 2) snprintf(out + k, 3, "%02x", (unsigned char)*s);
    out[k] = 0;
}

static const char *HOW =
    "Set RAILTRACK_PYTHON to a python3 (same version as at build time, with a shared libpython, "
    "numpy and scipy), e.g. RAILTRACK_PYTHON=/path/to/venv/bin/python; `railtrack fmu-env` prints the "
    "settings of the Python it runs in.";

static int start(const Settings *s, char *err, size_t n) {
    void *lib = dlopen(s->libpython, RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE);
    if (!lib) {
        snprintf(err, n, "cannot load libpython %s (from %s): %s. %s", s->libpython, s->source, dlerror(), HOW);
        return -1;
    }
    InitConfigF initConfig = (InitConfigF)dlsym(lib, "PyConfig_InitPythonConfig");
    SetStrF setStr = (SetStrF)dlsym(lib, "PyConfig_SetBytesString");
    InitFromConfigF initFrom = (InitFromConfigF)dlsym(lib, "Py_InitializeFromConfig");
    ClearF clear = (ClearF)dlsym(lib, "PyConfig_Clear");
    StatusExcF isExc = (StatusExcF)dlsym(lib, "PyStatus_Exception");
    RunF run = (RunF)dlsym(lib, "PyRun_SimpleString");
    SaveF save = (SaveF)dlsym(lib, "PyEval_SaveThread");
    IsInitF isInit = (IsInitF)dlsym(lib, "Py_IsInitialized");
    VersionF version = (VersionF)dlsym(lib, "Py_GetVersion");
    if (!initConfig || !setStr || !initFrom || !clear || !isExc || !run || !save || !isInit || !version) {
        snprintf(err, n, "%s (from %s) lacks the Python 3.8+ initialisation API. %s", s->libpython, s->source, HOW);
        return -1;
    }
    char want[32];
    snprintf(want, sizeof(want), "%d.%d.", PY_MAJOR_VERSION, PY_MINOR_VERSION);
    if (strncmp(version(), want, strlen(want)) != 0) {
        snprintf(err, n, "%s (from %s) is Python %.20s, this FMU was built for Python %d.%d. %s", s->libpython,
                 s->source, version(), PY_MAJOR_VERSION, PY_MINOR_VERSION, HOW);
        return -1;
    }
    if (isInit()) return 0; /* started meanwhile by someone else in this process */
    PyConfig config;
    initConfig(&config);
    config.install_signal_handlers = 0; /* the host keeps its signals */
    config.parse_argv = 0;
    PyStatus st = setStr(&config, &config.home, s->home);
    if (!isExc(st) && s->executable[0]) st = setStr(&config, &config.executable, s->executable);
    if (!isExc(st) && s->executable[0]) st = setStr(&config, &config.program_name, s->executable);
    if (!isExc(st)) st = initFrom(&config);
    clear(&config);
    if (isExc(st)) {
        snprintf(err, n, "Python %s (home %s, from %s) did not start: %s%s%s. %s", s->libpython, s->home, s->source,
                 st.func ? st.func : "", st.func ? ": " : "", st.err_msg ? st.err_msg : "error", HOW);
        return -1;
    }
    /* the recorded site directories (a virtual environment's site-packages, .pth files included) */
    char code[MAXSITE * (2 * PATHLEN + 64) + 256];
    size_t k = (size_t)snprintf(code, sizeof(code), "import site\n");
    for (int i = 0; i < s->nsite && k < sizeof(code); i++) {
        char hex[2 * PATHLEN + 1];
        hexlify(s->site[i], hex, sizeof(hex));
        k += (size_t)snprintf(code + k, sizeof(code) - k, "site.addsitedir(bytes.fromhex('%s').decode())\n", hex);
    }
    int ok = run(code) == 0 && run("import numpy") == 0;
    save(); /* release the GIL: pythonfmu takes it per call (PyGILState_Ensure) */
    if (!ok) {
        snprintf(err, n, "Python %s (home %s, from %s) started but cannot import numpy (site directories: %d "
                 "recorded; the traceback is on stderr). %s", s->libpython, s->home, s->source, s->nsite, HOW);
        return -1;
    }
    return 0;
}

/* Called by the proxy before it loads pythonfmu's library. 0: Python is running. */
int railtrack_python_boot(const char *resources, char *err, size_t n) {
    if (booted) return 0;
    if (boot_error[0]) {
        snprintf(err, n, "%s", boot_error);
        return -1;
    }
    IsInitF hostInit = (IsInitF)dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    if (hostInit && hostInit()) {
        booted = 1;
        return 0;
    }
    static Settings s;
    static char text[MAXSITE * PATHLEN + 4 * PATHLEN];
    char tried[8192] = "", why[PATHLEN + 256], script[PATHLEN], recorded[PATHLEN];
    size_t t = 0;
    snprintf(script, sizeof(script), "%s/fmu_common/python_env.py", resources);
    snprintf(recorded, sizeof(recorded), "%s/railtrack_python.txt", resources);
    const char *env = getenv("RAILTRACK_PYTHON");
    int found = 0;
    if (env && *env) {
        snprintf(s.source, sizeof(s.source), "RAILTRACK_PYTHON=%s", env);
        if (run_python(env, script, text, sizeof(text)) != 0 || parse_settings(text, &s) != 0)
            snprintf(why, sizeof(why), "it did not run %s", script);
        else
            check_settings(&s, why, sizeof(why));
        if (why[0]) {
            snprintf(boot_error, sizeof(boot_error), "cannot use RAILTRACK_PYTHON=%s: %s. %s", env, why, HOW);
            snprintf(err, n, "%s", boot_error);
            return -1;
        }
        found = 1;
    }
    if (!found) {
        snprintf(s.source, sizeof(s.source), "%s", recorded);
        if (read_file(recorded, text, sizeof(text)) != 0 || parse_settings(text, &s) != 0)
            snprintf(why, sizeof(why), "missing or unreadable");
        else
            check_settings(&s, why, sizeof(why));
        if (why[0]) t += (size_t)snprintf(tried + t, sizeof(tried) - t, "the build's Python (%s): %s; ", recorded, why);
        else found = 1;
    }
    if (!found) {
        snprintf(s.source, sizeof(s.source), "python3 on PATH");
        if (run_python("python3", script, text, sizeof(text)) != 0 || parse_settings(text, &s) != 0)
            snprintf(why, sizeof(why), "none found or it did not run %s", script);
        else
            check_settings(&s, why, sizeof(why));
        if (why[0] && t < sizeof(tried)) snprintf(tried + t, sizeof(tried) - t, "python3 on PATH: %s", why);
        else if (!why[0]) found = 1;
    }
    if (!found) {
        snprintf(boot_error, sizeof(boot_error), "no usable Python for this FMU. Looked for RAILTRACK_PYTHON (not set), %s. %s",
                 tried, HOW);
        snprintf(err, n, "%s", boot_error);
        return -1;
    }
    if (start(&s, boot_error, sizeof(boot_error)) != 0) {
        snprintf(err, n, "%s", boot_error);
        return -1;
    }
    booted = 1;
    return 0;
}
