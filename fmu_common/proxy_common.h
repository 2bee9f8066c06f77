/* proxy_common.h - shared by the FMI 2.0 and FMI 3.0 proxies (proxy_common.c). */
#ifndef RAILTRACK_PROXY_COMMON_H
#define RAILTRACK_PROXY_COMMON_H
#include <stddef.h>

/* the message of the last failed load_inner() */
extern char load_error[8192];
/* the wrapped pythonfmu library INNER_NAME beside the FMU's binary, loaded once (NULL: see load_error) */
void *load_inner(void);
/* a function of the wrapped library (NULL before load_inner or if absent) */
void *sym(const char *name);
/* fmuResourceLocation or resourcePath -> the local path of the FMU's resources folder: 0, or -1
   with a message in err */
int resource_path(const char *uri, char *out, size_t n, char *err, size_t errn);
/* msg with every '%' doubled (malloc'ed; NULL when out of memory) */
char *escape_percent(const char *message);
/* python_boot.c: start the FMU's Python in a host that is not Python (0: running) */
int railtrack_python_boot(const char *resources, char *err, size_t n);
#endif
