/* The FMI 2.0 callbacks emsus hands an FMU. The logger is variadic (printf-like), which Rust
 * cannot define: it formats the message here and hands it to the sink Rust registered. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

typedef void (*emsus_fmi_sink)(void *env, const char *instance, int status, const char *category,
                               const char *message);

static emsus_fmi_sink sink = NULL;

void emsus_fmi_set_sink(emsus_fmi_sink s) { sink = s; }

static void logger(void *env, const char *instance, int status, const char *category,
                   const char *message, ...) {
    char text[4096];
    va_list ap;
    va_start(ap, message);
    if (message) {
        vsnprintf(text, sizeof text, message, ap);
    } else {
        text[0] = '\0';
    }
    va_end(ap);
    if (sink) {
        sink(env, instance, status, category, text);
    }
}

typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*allocate_memory)(size_t, size_t);
    void (*free_memory)(void *);
    void (*step_finished)(void *, int);
    void *component_environment;
} emsus_fmi2_callbacks;

void emsus_fmi2_fill_callbacks(emsus_fmi2_callbacks *cb, void *env) {
    cb->logger = logger;
    cb->allocate_memory = calloc;
    cb->free_memory = free;
    cb->step_finished = NULL;
    cb->component_environment = env;
}
