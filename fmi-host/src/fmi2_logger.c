/* The FMI 2.0 logger callback of rcdpr-fmi-host.
 *
 * fmi2CallbackLogger is variadic: the FMU passes a printf format and its arguments. Stable
 * Rust cannot define a variadic function, so this shim formats the message with vsnprintf
 * and calls a non-variadic Rust function. The Rust side passes, as the FMU's component
 * environment, a pointer to a struct whose first field is that function and whose second
 * is the Rust state it needs; the shim references no Rust symbol by name.
 *
 * FMI 2.0 also lets a message name variables as #<Type><valueReference>#; those are left
 * as they are (the host does not substitute values).
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

typedef void (*rcdpr_fmi2_sink)(void *state, const char *instance_name, int status, const char *category,
                                const char *message);

struct rcdpr_fmi2_env {
    rcdpr_fmi2_sink sink;
    void *state;
};

/* Matches fmi2CallbackLogger: fmi2ComponentEnvironment, fmi2String, fmi2Status (an enum,
 * passed as int), fmi2String, fmi2String, ... */
void rcdpr_fmi2_logger(void *env, const char *instance_name, int status, const char *category, const char *message,
                       ...) {
    struct rcdpr_fmi2_env *e = (struct rcdpr_fmi2_env *)env;
    char small[1024];
    char *text = small;
    char *big = NULL;
    va_list ap;
    int n;

    if (e == NULL || e->sink == NULL) {
        return;
    }
    if (message == NULL) {
        e->sink(e->state, instance_name, status, category, "");
        return;
    }
    va_start(ap, message);
    n = vsnprintf(small, sizeof small, message, ap);
    va_end(ap);
    if (n < 0) {
        /* An encoding error in the format: pass the format itself rather than nothing. */
        text = (char *)message;
    } else if ((size_t)n >= sizeof small) {
        big = (char *)malloc((size_t)n + 1);
        if (big != NULL) {
            va_start(ap, message);
            vsnprintf(big, (size_t)n + 1, message, ap);
            va_end(ap);
            text = big;
        } /* else: keep the truncated text */
    }
    e->sink(e->state, instance_name, status, category, text);
    free(big);
}
