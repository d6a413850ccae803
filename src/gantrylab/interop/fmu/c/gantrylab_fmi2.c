/*
 * The FMI 2.0 functions of a gantrylab crane, model exchange and co-simulation.
 *
 * One array of reals holds every variable, indexed by value reference (the
 * layout, the sizes and the start values are in the generated
 * gantrylab_model.h / gantrylab_model.c).  The state derivative solves
 * M(q) qdd = f(q, qd, u) with Gaussian elimination (partial pivoting), M and f
 * from the generated gl_mass_forcing.  fmi2DoStep integrates with the classical
 * fourth-order Runge-Kutta method, in equal internal steps of at most
 * GL_CS_STEP, the inputs held at their values of the step's start.
 *
 * Not provided (the model description says so): FMU states, directional
 * derivatives, input derivatives, asynchronous steps.
 */

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "gantrylab_model.h"

#define GL_NZ (2 * GL_NQ)
#define GL_MAX_SUBSTEPS 1e12 /* internal steps of one fmi2DoStep, at most (the count fits a long) */

typedef enum { PHASE_INSTANTIATED, PHASE_INITIALIZATION, PHASE_RUNNING, PHASE_TERMINATED, PHASE_ERROR } Phase;

typedef struct {
    double r[GL_NR];
    double time;
    int stale; /* derivatives and outputs not yet computed for the current values */
    Phase phase;
    fmi2Type type;
    fmi2Boolean logging;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment environment;
    char *name;
} Instance;

static void report(Instance *c, fmi2Status status, const char *category, const char *format, ...) {
    char message[512];
    va_list args;
    if (c == NULL || c->logger == NULL) return;
    if (status == fmi2OK && !c->logging) return;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    c->logger(c->environment, c->name, status, category, "%s", message);
}

static fmi2Status fail(Instance *c, const char *format, const char *what) {
    report(c, fmi2Error, "logStatusError", format, what);
    if (c != NULL) c->phase = PHASE_ERROR;
    return fmi2Error;
}

/* Solve a x = b for x (a: n x n row-major, overwritten; b overwritten with x); 0, or -1 if a is singular. */
static int solve(int n, double *a, double *b) {
    int i, j, k;
    for (k = 0; k < n; k++) {
        int pivot = k;
        for (i = k + 1; i < n; i++)
            if (fabs(a[i * n + k]) > fabs(a[pivot * n + k])) pivot = i;
        if (!(fabs(a[pivot * n + k]) > 0.0)) return -1;
        if (pivot != k) {
            double t;
            for (j = 0; j < n; j++) {
                t = a[k * n + j];
                a[k * n + j] = a[pivot * n + j];
                a[pivot * n + j] = t;
            }
            t = b[k];
            b[k] = b[pivot];
            b[pivot] = t;
        }
        for (i = k + 1; i < n; i++) {
            double factor = a[i * n + k] / a[k * n + k];
            for (j = k; j < n; j++) a[i * n + j] -= factor * a[k * n + j];
            b[i] -= factor * b[k];
        }
    }
    for (k = n - 1; k >= 0; k--) {
        double s = b[k];
        for (j = k + 1; j < n; j++) s -= a[k * n + j] * b[j];
        b[k] = s / a[k * n + k];
    }
    return 0;
}

/* dz = dz/dt at state z (parameters p, inputs u); 0, or -1 if M is singular or a value is not finite. */
static int derivative(const double *p, const double *u, const double *z, double *dz) {
    double q[GL_NQ], qd[GL_NQ], mass[GL_NQ * GL_NQ], force[GL_NQ];
    int i;
    for (i = 0; i < GL_NQ; i++) {
        q[i] = z[GL_Q_INDEX[i]];
        qd[i] = z[GL_QD_INDEX[i]];
    }
    gl_mass_forcing(p, q, qd, u, mass, force);
    if (solve(GL_NQ, mass, force) != 0) return -1;
    for (i = 0; i < GL_NQ; i++) {
        dz[GL_Q_INDEX[i]] = qd[i];
        dz[GL_QD_INDEX[i]] = force[i];
        if (!isfinite(force[i])) return -1;
    }
    return 0;
}

/* Compute the derivatives and the outputs of the current values, if not done yet. */
static fmi2Status update(Instance *c) {
    double q[GL_NQ], qd[GL_NQ];
    const double *z = c->r + GL_VR_STATES;
    int i;
    if (!c->stale) return fmi2OK;
    if (derivative(c->r + GL_VR_PARAMETERS, c->r + GL_VR_INPUTS, z, c->r + GL_VR_DERIVATIVES) != 0)
        return fail(c, "%s: the mass matrix is singular or a derivative is not finite", "derivatives");
    for (i = 0; i < GL_NQ; i++) {
        q[i] = z[GL_Q_INDEX[i]];
        qd[i] = z[GL_QD_INDEX[i]];
    }
    c->r[GL_VR_ENERGY] = gl_energy(c->r + GL_VR_PARAMETERS, q, qd);
    c->stale = 0;
    return fmi2OK;
}

static int known(fmi2ValueReference vr) { return vr < GL_NR; }

static int within(fmi2ValueReference vr, unsigned first, unsigned count) { return vr >= first && vr < first + count; }

static int is_state(fmi2ValueReference vr) { return within(vr, GL_VR_STATES, GL_NZ); }

static int is_input(fmi2ValueReference vr) { return within(vr, GL_VR_INPUTS, GL_NU); }

static int is_parameter(fmi2ValueReference vr) { return within(vr, GL_VR_PARAMETERS, GL_NP); }

/* ------------------------------------------------------------------ common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *c = (Instance *)comp;
    (void)nCategories;
    (void)categories;
    if (c == NULL) return fmi2Error;
    c->logging = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *c;
    (void)fmuResourceLocation;
    (void)visible;
    if (instanceName == NULL || fmuGUID == NULL) return NULL;
    if (strcmp(fmuGUID, GL_GUID) != 0) {
        if (functions != NULL && functions->logger != NULL)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "GUID %s does not match this FMU's %s", fmuGUID, GL_GUID);
        return NULL;
    }
    c = (Instance *)calloc(1, sizeof(Instance));
    if (c == NULL) return NULL;
    c->name = (char *)malloc(strlen(instanceName) + 1);
    if (c->name == NULL) {
        free(c);
        return NULL;
    }
    strcpy(c->name, instanceName);
    if (functions != NULL) {
        c->logger = functions->logger;
        c->environment = functions->componentEnvironment;
    }
    c->type = fmuType;
    c->logging = loggingOn;
    memcpy(c->r, GL_START, sizeof c->r);
    c->time = 0.0;
    c->stale = 1;
    c->phase = PHASE_INSTANTIATED;
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (c == NULL) return;
    free(c->name);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *c = (Instance *)comp;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (c == NULL) return fmi2Error;
    if (c->phase != PHASE_INSTANTIATED) return fail(c, "%s: only before the initialization", "fmi2SetupExperiment");
    c->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (c == NULL) return fmi2Error;
    if (c->phase != PHASE_INSTANTIATED) return fail(c, "%s: not in the instantiated state", "fmi2EnterInitializationMode");
    c->phase = PHASE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (c == NULL) return fmi2Error;
    if (c->phase != PHASE_INITIALIZATION) return fail(c, "%s: not in initialization mode", "fmi2ExitInitializationMode");
    c->phase = PHASE_RUNNING;
    c->stale = 1;
    return update(c);
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (c == NULL) return fmi2Error;
    c->phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (c == NULL) return fmi2Error;
    memcpy(c->r, GL_START, sizeof c->r);
    c->time = 0.0;
    c->stale = 1;
    c->phase = PHASE_INSTANTIATED;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    size_t i;
    if (c == NULL) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) return fail(c, "%s: a NULL array", "fmi2GetReal");
    for (i = 0; i < nvr; i++) {
        if (!known(vr[i])) return fail(c, "fmi2GetReal: %s", "unknown value reference");
        if (vr[i] >= GL_VR_DERIVATIVES && !is_input(vr[i]) && !is_parameter(vr[i]) && update(c) != fmi2OK)
            return fmi2Error;
        value[i] = c->r[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    size_t i;
    if (c == NULL) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) return fail(c, "%s: a NULL array", "fmi2SetReal");
    for (i = 0; i < nvr; i++) {
        fmi2ValueReference k = vr[i];
        int early = c->phase == PHASE_INSTANTIATED || c->phase == PHASE_INITIALIZATION;
        if (!known(k)) return fail(c, "fmi2SetReal: %s", "unknown value reference");
        if (!(is_input(k) || ((is_state(k) || is_parameter(k)) && early)))
            return fail(c, "fmi2SetReal: %s cannot be set now (inputs at any time; states and parameters "
                           "before the end of the initialization)", GL_NAMES[k]);
        c->r[k] = value[i];
    }
    c->stale = 1;
    return fmi2OK;
}

static fmi2Status none(Instance *c, size_t nvr, const char *function) {
    if (c == NULL) return fmi2Error;
    return nvr == 0 ? fmi2OK : fail(c, "%s: this FMU has only real variables", function);
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)vr;
    (void)value;
    return none((Instance *)comp, nvr, "fmi2GetInteger");
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    return none((Instance *)comp, nvr, "fmi2GetBoolean");
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr;
    (void)value;
    return none((Instance *)comp, nvr, "fmi2GetString");
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    (void)vr;
    (void)value;
    return none((Instance *)comp, nvr, "fmi2SetInteger");
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    return none((Instance *)comp, nvr, "fmi2SetBoolean");
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr;
    (void)value;
    return none((Instance *)comp, nvr, "fmi2SetString");
}

static fmi2Status unsupported(fmi2Component comp, const char *function) {
    return fail((Instance *)comp, "%s is not provided by this FMU", function);
}

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    (void)state;
    return unsupported(comp, "fmi2GetFMUstate");
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state) {
    (void)state;
    return unsupported(comp, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    (void)state;
    return unsupported(comp, "fmi2FreeFMUstate");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size) {
    (void)state;
    (void)size;
    return unsupported(comp, "fmi2SerializedFMUstateSize");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    (void)state;
    (void)bytes;
    (void)size;
    return unsupported(comp, "fmi2SerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    (void)bytes;
    (void)size;
    (void)state;
    return unsupported(comp, "fmi2DeSerializeFMUstate");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return unsupported(comp, "fmi2GetDirectionalDerivative");
}

/* ------------------------------------------------------------------ model exchange */

fmi2Status fmi2EnterEventMode(fmi2Component comp) { return comp == NULL ? fmi2Error : fmi2OK; }

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info) {
    if (comp == NULL || info == NULL) return fmi2Error;
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp) { return comp == NULL ? fmi2Error : fmi2OK; }

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    if (comp == NULL) return fmi2Error;
    if (enterEventMode != NULL) *enterEventMode = fmi2False;
    if (terminateSimulation != NULL) *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time) {
    Instance *c = (Instance *)comp;
    if (c == NULL) return fmi2Error;
    c->time = time; /* the crane is time-invariant */
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx) {
    Instance *c = (Instance *)comp;
    if (c == NULL) return fmi2Error;
    if (nx != GL_NZ) return fail(c, "%s: wrong number of states", "fmi2SetContinuousStates");
    if (x == NULL) return fail(c, "%s: a NULL array", "fmi2SetContinuousStates");
    memcpy(c->r + GL_VR_STATES, x, GL_NZ * sizeof(double));
    c->stale = 1;
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx) {
    Instance *c = (Instance *)comp;
    if (c == NULL) return fmi2Error;
    if (nx != GL_NZ) return fail(c, "%s: wrong number of states", "fmi2GetDerivatives");
    if (derivatives == NULL) return fail(c, "%s: a NULL array", "fmi2GetDerivatives");
    if (update(c) != fmi2OK) return fmi2Error;
    memcpy(derivatives, c->r + GL_VR_DERIVATIVES, GL_NZ * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[], size_t ni) {
    Instance *c = (Instance *)comp;
    (void)eventIndicators;
    if (c == NULL) return fmi2Error;
    return ni == 0 ? fmi2OK : fail(c, "%s: this FMU has no event indicators", "fmi2GetEventIndicators");
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx) {
    Instance *c = (Instance *)comp;
    if (c == NULL) return fmi2Error;
    if (nx != GL_NZ) return fail(c, "%s: wrong number of states", "fmi2GetContinuousStates");
    if (x == NULL) return fail(c, "%s: a NULL array", "fmi2GetContinuousStates");
    memcpy(x, c->r + GL_VR_STATES, GL_NZ * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[], size_t nx) {
    Instance *c = (Instance *)comp;
    size_t i;
    if (c == NULL) return fmi2Error;
    if (nx != GL_NZ) return fail(c, "%s: wrong number of states", "fmi2GetNominalsOfContinuousStates");
    if (x_nominal == NULL) return fail(c, "%s: a NULL array", "fmi2GetNominalsOfContinuousStates");
    for (i = 0; i < nx; i++) x_nominal[i] = 1.0;
    return fmi2OK;
}

/* ------------------------------------------------------------------ co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(comp, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(comp, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    Instance *c = (Instance *)comp;
    double *z, *p, *u, k1[GL_NZ], k2[GL_NZ], k3[GL_NZ], k4[GL_NZ], w[GL_NZ], h;
    long steps, s;
    int i;
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    if (c == NULL) return fmi2Error;
    if (c->phase != PHASE_RUNNING) return fail(c, "%s: not after the initialization", "fmi2DoStep");
    if (!(communicationStepSize >= 0.0 && communicationStepSize / GL_CS_STEP < GL_MAX_SUBSTEPS))
        return fail(c, "%s: the step size must be >= 0 and finite, at most 1e12 internal steps", "fmi2DoStep");
    z = c->r + GL_VR_STATES;
    p = c->r + GL_VR_PARAMETERS;
    u = c->r + GL_VR_INPUTS;
    steps = (long)ceil(communicationStepSize / GL_CS_STEP * (1.0 - 1e-12));
    if (steps < 1) steps = 1;
    h = communicationStepSize / (double)steps;
    for (s = 0; s < steps && communicationStepSize > 0.0; s++) {
        if (derivative(p, u, z, k1) != 0) goto singular;
        for (i = 0; i < GL_NZ; i++) w[i] = z[i] + 0.5 * h * k1[i];
        if (derivative(p, u, w, k2) != 0) goto singular;
        for (i = 0; i < GL_NZ; i++) w[i] = z[i] + 0.5 * h * k2[i];
        if (derivative(p, u, w, k3) != 0) goto singular;
        for (i = 0; i < GL_NZ; i++) w[i] = z[i] + h * k3[i];
        if (derivative(p, u, w, k4) != 0) goto singular;
        for (i = 0; i < GL_NZ; i++) z[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    c->time = currentCommunicationPoint + communicationStepSize;
    c->stale = 1;
    return update(c);
singular:
    return fail(c, "%s: the mass matrix is singular or a derivative is not finite", "fmi2DoStep");
}

fmi2Status fmi2CancelStep(fmi2Component comp) { return unsupported(comp, "fmi2CancelStep"); }

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    return comp == NULL ? fmi2Error : fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    Instance *c = (Instance *)comp;
    if (c == NULL) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    if (value == NULL) return fail(c, "%s: a NULL pointer", "fmi2GetRealStatus");
    *value = c->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    return comp == NULL ? fmi2Error : fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s;
    (void)value;
    return comp == NULL ? fmi2Error : fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    return comp == NULL ? fmi2Error : fmi2Discard;
}
