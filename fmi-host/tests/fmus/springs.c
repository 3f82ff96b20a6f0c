/* A test FMU for rcdpr-fmi-host: a point mass on four zero-rest-length springs, FMI 2.0 or
 * FMI 3.0 Co-Simulation (compile with -DFMI_MAJOR=2 or 3). Written for the tests from the
 * standard's C API (the few types it needs are declared here, not copied headers).
 *
 * Model: spring i pulls the mass at p = (x, y) towards its anchor a_i = (q[i], q[4+i]) with
 * stiffness k_i = k * health[i]; viscous damping c. So m p'' = sum k_i (a_i - p) - c p', a
 * damped oscillator towards the stiffness-weighted centroid of the anchors. The angle obeys
 * J phi'' = -k_phi phi - c_phi phi'. Outputs: pose (x, y, phi), velocity (vx, vy, omega),
 * tension[i] = k_i |a_i - p|, stiffness[i] = k_i. Each doStep integrates with RK4 in
 * `substeps` substeps (an FMI 2 Integer / FMI 3 UInt64 parameter, default 10; 0 makes doStep
 * only advance the time: a near-empty step, for measuring a host's overhead). The Boolean
 * parameter `lock_rotation` (default false) holds phi at phi0.
 *
 * Faults for the host's error paths (parameters, 0 = never): fail_at_step = N makes the
 * N-th doStep log an error and return fail_status (2 Discard, 3 Error, 4 Fatal);
 * warn_at_step = N makes it return Warning; hang_at_step = N loops forever in doStep;
 * crash_at_step = N writes through NULL (SIGSEGV). Terminate and FreeInstance each log
 * one line (category "logEvents") so a test can count them.
 */
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#if !defined(FMI_MAJOR) || (FMI_MAJOR != 2 && FMI_MAJOR != 3)
#error "compile with -DFMI_MAJOR=2 or -DFMI_MAJOR=3"
#endif

#define EXPORT __attribute__((visibility("default")))

/* Value references (the same in both versions). */
enum {
    VR_M = 0, VR_K, VR_C, VR_X0, VR_Y0, VR_PHI0, VR_KPHI, VR_CPHI, VR_J,
    VR_FAIL_AT = 9, VR_FAIL_STATUS, VR_WARN_AT, VR_HANG_AT, VR_CRASH_AT,
    VR_Q = 20,       /* 20..27 */
    VR_HEALTH = 28,  /* 28..31 */
    VR_X = 40, VR_Y, VR_PHI, VR_VX, VR_VY, VR_OMEGA,
    VR_TENSION = 50,   /* 50..53 */
    VR_STIFFNESS = 54, /* 54..57 */
    VR_SUBSTEPS = 60,  /* Integer / UInt64 */
    VR_LOCK_ROTATION = 61, /* Boolean */
    VR_TIME = 100,
};

typedef struct {
    double m, k, c, x0, y0, phi0, k_phi, c_phi, J;
    double fail_at, fail_status, warn_at, hang_at, crash_at;
    double q[8], health[4];
    uint64_t substeps;
    bool lock_rotation;
    double s[6]; /* x, y, phi, vx, vy, omega */
    double time;
    long steps;
    char name[64];
    void *env;
#if FMI_MAJOR == 2
    const struct fmi2Callbacks *cb;
#else
    void (*log)(void *env, int status, const char *category, const char *message);
#endif
} Model;

static void deriv(const Model *M, const double s[6], double d[6]) {
    double fx = 0, fy = 0;
    for (int i = 0; i < 4; i++) {
        double ki = M->k * M->health[i];
        fx += ki * (M->q[i] - s[0]);
        fy += ki * (M->q[4 + i] - s[1]);
    }
    d[0] = s[3];
    d[1] = s[4];
    d[2] = s[5];
    d[3] = (fx - M->c * s[3]) / M->m;
    d[4] = (fy - M->c * s[4]) / M->m;
    d[5] = (-M->k_phi * s[2] - M->c_phi * s[5]) / M->J;
    if (M->lock_rotation) d[2] = d[5] = 0.0;
}

static void rk4(Model *M, double h) {
    double k1[6], k2[6], k3[6], k4[6], t[6];
    deriv(M, M->s, k1);
    for (int j = 0; j < 6; j++) t[j] = M->s[j] + 0.5 * h * k1[j];
    deriv(M, t, k2);
    for (int j = 0; j < 6; j++) t[j] = M->s[j] + 0.5 * h * k2[j];
    deriv(M, t, k3);
    for (int j = 0; j < 6; j++) t[j] = M->s[j] + h * k3[j];
    deriv(M, t, k4);
    for (int j = 0; j < 6; j++) M->s[j] += h / 6.0 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
}

static void defaults(Model *M) {
    M->m = 2.0; M->k = 25.0; M->c = 3.0;
    M->x0 = 0.0; M->y0 = 0.0; M->phi0 = 0.0;
    M->k_phi = 4.0; M->c_phi = 0.5; M->J = 0.1;
    M->fail_at = 0; M->fail_status = 3; M->warn_at = 0; M->hang_at = 0; M->crash_at = 0;
    M->substeps = 10; M->lock_rotation = false;
    for (int i = 0; i < 8; i++) M->q[i] = 0.0;
    for (int i = 0; i < 4; i++) M->health[i] = 1.0;
}

static double *param(Model *M, unsigned vr) {
    switch (vr) {
    case VR_M: return &M->m;
    case VR_K: return &M->k;
    case VR_C: return &M->c;
    case VR_X0: return &M->x0;
    case VR_Y0: return &M->y0;
    case VR_PHI0: return &M->phi0;
    case VR_KPHI: return &M->k_phi;
    case VR_CPHI: return &M->c_phi;
    case VR_J: return &M->J;
    case VR_FAIL_AT: return &M->fail_at;
    case VR_FAIL_STATUS: return &M->fail_status;
    case VR_WARN_AT: return &M->warn_at;
    case VR_HANG_AT: return &M->hang_at;
    case VR_CRASH_AT: return &M->crash_at;
    default:
        if (vr >= VR_Q && vr < VR_Q + 8) return &M->q[vr - VR_Q];
        if (vr >= VR_HEALTH && vr < VR_HEALTH + 4) return &M->health[vr - VR_HEALTH];
        return NULL;
    }
}

/* 0 ok, -1 unknown reference. */
static int get_one(const Model *M, unsigned vr, double *out) {
    if (vr >= VR_X && vr <= VR_OMEGA) { *out = M->s[vr - VR_X]; return 0; }
    if (vr >= VR_TENSION && vr < VR_TENSION + 4) {
        int i = vr - VR_TENSION;
        double dx = M->q[i] - M->s[0], dy = M->q[4 + i] - M->s[1];
        *out = M->k * M->health[i] * sqrt(dx * dx + dy * dy);
        return 0;
    }
    if (vr >= VR_STIFFNESS && vr < VR_STIFFNESS + 4) { *out = M->k * M->health[vr - VR_STIFFNESS]; return 0; }
    if (vr == VR_TIME) { *out = M->time; return 0; }
    double *p = param((Model *)M, vr);
    if (p == NULL) return -1;
    *out = *p;
    return 0;
}

static void init_state(Model *M) {
    M->s[0] = M->x0; M->s[1] = M->y0; M->s[2] = M->phi0;
    M->s[3] = M->s[4] = M->s[5] = 0.0;
}

/* ---- the log, per version ---------------------------------------------------------------- */

#if FMI_MAJOR == 2
typedef void (*fmi2Logger)(void *env, const char *name, int status, const char *category, const char *message, ...);
struct fmi2Callbacks {
    fmi2Logger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, int);
    void *componentEnvironment;
};
/* Variadic on purpose: the host's shim must format it. */
#define LOG(M, status, category, ...) (M)->cb->logger((M)->env, (M)->name, status, category, __VA_ARGS__)
#else
static void log3(Model *M, int status, const char *category, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
#include <stdarg.h>
static void log3(Model *M, int status, const char *category, const char *fmt, ...) {
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (M->log) M->log(M->env, status, category, buf);
}
#define LOG(M, status, category, ...) log3(M, status, category, __VA_ARGS__)
#endif

/* 0 OK, 1 Warning, other: a failing status. */
static int step(Model *M, double t, double h) {
    M->steps++;
    if (M->hang_at > 0 && M->steps == (long)M->hang_at) {
        for (;;) sleep(1);
    }
    if (M->crash_at > 0 && M->steps == (long)M->crash_at) {
        /* A real invalid access, not raise(SIGSEGV): a host's SIGSEGV handler (Rust's
         * stack-overflow guard is one) returns from a raised signal and the step goes on. */
        *(volatile int *)NULL = 1;
    }
    if (M->fail_at > 0 && M->steps == (long)M->fail_at) {
        LOG(M, (int)M->fail_status, "logStatusError", "simulated failure: spring %d snapped at step %ld (t = %g s)", 2,
            M->steps, t);
        return (int)M->fail_status;
    }
    for (uint64_t i = 0; i < M->substeps; i++) rk4(M, h / (double)M->substeps);
    M->time = t + h;
    if (M->warn_at > 0 && M->steps == (long)M->warn_at) {
        LOG(M, 1, "logStatusWarning", "step %ld: spring stretched beyond its rating", M->steps);
        return 1;
    }
    return 0;
}

#if FMI_MAJOR == 2
/* ---- FMI 2.0 -------------------------------------------------------------------------- */
typedef void *fmi2Component;

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }
EXPORT int fmi2SetDebugLogging(fmi2Component c, int on, size_t n, const char *const cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return 0;
}

EXPORT fmi2Component fmi2Instantiate(const char *name, int type, const char *guid, const char *resources,
                                     const struct fmi2Callbacks *cb, int visible, int loggingOn) {
    (void)visible; (void)loggingOn;
    if (cb == NULL || cb->logger == NULL || cb->allocateMemory == NULL) return NULL;
    if (type != 1 || strcmp(guid, "{springs-2}") != 0 || strncmp(resources, "file://", 7) != 0) {
        cb->logger(cb->componentEnvironment, name, 3, "logStatusError",
                   "fmi2Instantiate: bad type %d, guid \"%s\" or resources \"%s\"", type, guid, resources);
        return NULL;
    }
    Model *M = (Model *)cb->allocateMemory(1, sizeof(Model));
    if (M == NULL) return NULL;
    defaults(M);
    snprintf(M->name, sizeof M->name, "%s", name);
    M->cb = cb;
    M->env = cb->componentEnvironment;
    return M;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Model *M = (Model *)c;
    if (M == NULL) return;
    LOG(M, 0, "logEvents", "fmi2FreeInstance after %ld steps", M->steps);
    M->cb->freeMemory(M);
}

EXPORT int fmi2SetupExperiment(fmi2Component c, int tolDef, double tol, double start, int stopDef, double stop) {
    Model *M = (Model *)c;
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    M->time = start;
    return 0;
}
EXPORT int fmi2EnterInitializationMode(fmi2Component c) { (void)c; return 0; }
EXPORT int fmi2ExitInitializationMode(fmi2Component c) { init_state((Model *)c); return 0; }
EXPORT int fmi2Terminate(fmi2Component c) {
    Model *M = (Model *)c;
    LOG(M, 0, "logEvents", "fmi2Terminate at t = %g s", M->time);
    return 0;
}
EXPORT int fmi2Reset(fmi2Component c) { defaults((Model *)c); return 0; }

EXPORT int fmi2GetReal(fmi2Component c, const unsigned vr[], size_t n, double v[]) {
    Model *M = (Model *)c;
    for (size_t i = 0; i < n; i++) {
        if (get_one(M, vr[i], &v[i]) != 0) {
            LOG(M, 3, "logStatusError", "fmi2GetReal: unknown value reference %u", vr[i]);
            return 3;
        }
    }
    return 0;
}
EXPORT int fmi2SetReal(fmi2Component c, const unsigned vr[], size_t n, const double v[]) {
    Model *M = (Model *)c;
    for (size_t i = 0; i < n; i++) {
        double *p = param(M, vr[i]);
        if (p == NULL) {
            LOG(M, 3, "logStatusError", "fmi2SetReal: value reference %u is not settable", vr[i]);
            return 3;
        }
        *p = v[i];
    }
    return 0;
}
EXPORT int fmi2SetInteger(fmi2Component c, const unsigned vr[], size_t n, const int v[]) {
    Model *M = (Model *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_SUBSTEPS || v[i] < 0) {
            LOG(M, 3, "logStatusError", "fmi2SetInteger: value reference %u, value %d", vr[i], v[i]);
            return 3;
        }
        M->substeps = (uint64_t)v[i];
    }
    return 0;
}
EXPORT int fmi2GetInteger(fmi2Component c, const unsigned vr[], size_t n, int v[]) {
    Model *M = (Model *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_SUBSTEPS) return 3;
        v[i] = (int)M->substeps;
    }
    return 0;
}
EXPORT int fmi2SetBoolean(fmi2Component c, const unsigned vr[], size_t n, const int v[]) {
    Model *M = (Model *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_LOCK_ROTATION) {
            LOG(M, 3, "logStatusError", "fmi2SetBoolean: value reference %u", vr[i]);
            return 3;
        }
        M->lock_rotation = v[i] != 0;
    }
    return 0;
}
EXPORT int fmi2GetBoolean(fmi2Component c, const unsigned vr[], size_t n, int v[]) {
    Model *M = (Model *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_LOCK_ROTATION) return 3;
        v[i] = M->lock_rotation;
    }
    return 0;
}
EXPORT int fmi2DoStep(fmi2Component c, double t, double h, int noPrior) {
    (void)noPrior;
    return step((Model *)c, t, h);
}

/* The rest of the API, so tools that resolve every function (FMPy) load the FMU: stubs
 * that answer Error. An empty parameter list accepts any arguments (C's unprototyped
 * definition; the caller cleans the stack). */
#define STUB(name) EXPORT int name() { return 3; }
STUB(fmi2CancelStep) STUB(fmi2CompletedIntegratorStep) STUB(fmi2DeSerializeFMUstate)
STUB(fmi2EnterContinuousTimeMode) STUB(fmi2EnterEventMode) STUB(fmi2FreeFMUstate)
STUB(fmi2GetBooleanStatus) STUB(fmi2GetContinuousStates) STUB(fmi2GetDerivatives)
STUB(fmi2GetDirectionalDerivative) STUB(fmi2GetEventIndicators) STUB(fmi2GetFMUstate)
STUB(fmi2GetIntegerStatus) STUB(fmi2GetNominalsOfContinuousStates) STUB(fmi2GetRealOutputDerivatives)
STUB(fmi2GetRealStatus) STUB(fmi2GetStatus) STUB(fmi2GetString) STUB(fmi2GetStringStatus)
STUB(fmi2NewDiscreteStates) STUB(fmi2SerializeFMUstate) STUB(fmi2SerializedFMUstateSize)
STUB(fmi2SetContinuousStates) STUB(fmi2SetFMUstate) STUB(fmi2SetRealInputDerivatives)
STUB(fmi2SetString) STUB(fmi2SetTime)
#else
/* ---- FMI 3.0 -------------------------------------------------------------------------- */
typedef void *fmi3Instance;
typedef void (*fmi3Log)(void *env, int status, const char *category, const char *message);

EXPORT const char *fmi3GetVersion(void) { return "3.0"; }

EXPORT fmi3Instance fmi3InstantiateCoSimulation(const char *name, const char *token, const char *resources,
                                                bool visible, bool loggingOn, bool eventModeUsed,
                                                bool earlyReturnAllowed, const unsigned required[], size_t nRequired,
                                                void *env, fmi3Log log, void *intermediateUpdate) {
    (void)visible; (void)loggingOn; (void)earlyReturnAllowed; (void)required; (void)nRequired;
    (void)intermediateUpdate;
    if (strcmp(token, "{springs-3}") != 0 || eventModeUsed || resources == NULL || resources[0] != '/') {
        if (log) log(env, 3, "logStatusError", "fmi3InstantiateCoSimulation: bad token, event mode or resources");
        return NULL;
    }
    Model *M = (Model *)calloc(1, sizeof(Model));
    if (M == NULL) return NULL;
    defaults(M);
    snprintf(M->name, sizeof M->name, "%s", name);
    M->env = env;
    M->log = log;
    return M;
}

EXPORT void fmi3FreeInstance(fmi3Instance c) {
    Model *M = (Model *)c;
    if (M == NULL) return;
    LOG(M, 0, "logEvents", "fmi3FreeInstance after %ld steps", M->steps);
    free(M);
}

EXPORT int fmi3EnterInitializationMode(fmi3Instance c, bool tolDef, double tol, double start, bool stopDef,
                                       double stop) {
    Model *M = (Model *)c;
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    M->time = start;
    return 0;
}
EXPORT int fmi3ExitInitializationMode(fmi3Instance c) { init_state((Model *)c); return 0; }
EXPORT int fmi3Terminate(fmi3Instance c) {
    Model *M = (Model *)c;
    LOG(M, 0, "logEvents", "fmi3Terminate at t = %g s", M->time);
    return 0;
}

EXPORT int fmi3GetFloat64(fmi3Instance c, const unsigned vr[], size_t n, double v[], size_t nv) {
    Model *M = (Model *)c;
    if (nv != n) return 3;
    for (size_t i = 0; i < n; i++) {
        if (get_one(M, vr[i], &v[i]) != 0) {
            LOG(M, 3, "logStatusError", "fmi3GetFloat64: unknown value reference %u", vr[i]);
            return 3;
        }
    }
    return 0;
}
EXPORT int fmi3SetFloat64(fmi3Instance c, const unsigned vr[], size_t n, const double v[], size_t nv) {
    Model *M = (Model *)c;
    if (nv != n) return 3;
    for (size_t i = 0; i < n; i++) {
        double *p = param(M, vr[i]);
        if (p == NULL) {
            LOG(M, 3, "logStatusError", "fmi3SetFloat64: value reference %u is not settable", vr[i]);
            return 3;
        }
        *p = v[i];
    }
    return 0;
}
EXPORT int fmi3SetUInt64(fmi3Instance c, const unsigned vr[], size_t n, const uint64_t v[], size_t nv) {
    Model *M = (Model *)c;
    if (nv != n) return 3;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_SUBSTEPS) {
            LOG(M, 3, "logStatusError", "fmi3SetUInt64: value reference %u is not settable", vr[i]);
            return 3;
        }
        M->substeps = v[i];
    }
    return 0;
}
EXPORT int fmi3GetUInt64(fmi3Instance c, const unsigned vr[], size_t n, uint64_t v[], size_t nv) {
    Model *M = (Model *)c;
    if (nv != n) return 3;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_SUBSTEPS) return 3;
        v[i] = M->substeps;
    }
    return 0;
}
EXPORT int fmi3SetBoolean(fmi3Instance c, const unsigned vr[], size_t n, const bool v[], size_t nv) {
    Model *M = (Model *)c;
    if (nv != n) return 3;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_LOCK_ROTATION) {
            LOG(M, 3, "logStatusError", "fmi3SetBoolean: value reference %u is not settable", vr[i]);
            return 3;
        }
        M->lock_rotation = v[i];
    }
    return 0;
}
EXPORT int fmi3GetBoolean(fmi3Instance c, const unsigned vr[], size_t n, bool v[], size_t nv) {
    Model *M = (Model *)c;
    if (nv != n) return 3;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_LOCK_ROTATION) return 3;
        v[i] = M->lock_rotation;
    }
    return 0;
}
EXPORT int fmi3DoStep(fmi3Instance c, double t, double h, bool noPrior, bool *eventHandlingNeeded,
                      bool *terminateSimulation, bool *earlyReturn, double *lastSuccessfulTime) {
    Model *M = (Model *)c;
    (void)noPrior;
    int status = step(M, t, h);
    *eventHandlingNeeded = false;
    *terminateSimulation = false;
    *earlyReturn = false;
    *lastSuccessfulTime = M->time;
    return status;
}

/* The rest of the API, so tools that resolve every function (FMPy) load the FMU: stubs
 * that answer Error. An empty parameter list accepts any arguments (C's unprototyped
 * definition; the caller cleans the stack). */
#define STUB(name) EXPORT int name() { return 3; }
EXPORT void *fmi3InstantiateModelExchange() { return NULL; }
EXPORT void *fmi3InstantiateScheduledExecution() { return NULL; }
STUB(fmi3ActivateModelPartition) STUB(fmi3CompletedIntegratorStep) STUB(fmi3DeserializeFMUState)
STUB(fmi3EnterConfigurationMode) STUB(fmi3EnterContinuousTimeMode) STUB(fmi3EnterEventMode)
STUB(fmi3EnterStepMode) STUB(fmi3EvaluateDiscreteStates) STUB(fmi3ExitConfigurationMode)
STUB(fmi3FreeFMUState) STUB(fmi3GetAdjointDerivative) STUB(fmi3GetBinary)
STUB(fmi3GetClock) STUB(fmi3GetContinuousStateDerivatives) STUB(fmi3GetContinuousStates)
STUB(fmi3GetDirectionalDerivative) STUB(fmi3GetEventIndicators) STUB(fmi3GetFMUState) STUB(fmi3GetFloat32)
STUB(fmi3GetInt16) STUB(fmi3GetInt32) STUB(fmi3GetInt64) STUB(fmi3GetInt8) STUB(fmi3GetIntervalDecimal)
STUB(fmi3GetIntervalFraction) STUB(fmi3GetNominalsOfContinuousStates) STUB(fmi3GetNumberOfContinuousStates)
STUB(fmi3GetNumberOfEventIndicators) STUB(fmi3GetNumberOfVariableDependencies) STUB(fmi3GetOutputDerivatives)
STUB(fmi3GetShiftDecimal) STUB(fmi3GetShiftFraction) STUB(fmi3GetString) STUB(fmi3GetUInt16)
STUB(fmi3GetUInt32) STUB(fmi3GetUInt8) STUB(fmi3GetVariableDependencies) STUB(fmi3Reset)
STUB(fmi3SerializeFMUState) STUB(fmi3SerializedFMUStateSize) STUB(fmi3SetBinary)
STUB(fmi3SetClock) STUB(fmi3SetContinuousStates) STUB(fmi3SetDebugLogging) STUB(fmi3SetFMUState)
STUB(fmi3SetFloat32) STUB(fmi3SetInt16) STUB(fmi3SetInt32) STUB(fmi3SetInt64) STUB(fmi3SetInt8)
STUB(fmi3SetIntervalDecimal) STUB(fmi3SetIntervalFraction) STUB(fmi3SetShiftDecimal)
STUB(fmi3SetShiftFraction) STUB(fmi3SetString) STUB(fmi3SetTime) STUB(fmi3SetUInt16) STUB(fmi3SetUInt32)
STUB(fmi3SetUInt8) STUB(fmi3UpdateDiscreteStates)
#endif
