/*
 * fmi2Functions.c - the FMI 2.0 Co-Simulation API on top of runtime.c.
 * Model Exchange entry points exist (the header declares them) and return
 * fmi2Error with a log line. All checks live in runtime.c.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "runtime.h"

#define INST ((ModelInstance *)c)

/* the importer's callbacks, copied at instantiation (owned by the instance) */
typedef struct {
    fmi2CallbackFunctions cb;
} Fmi2Env;

static void fmi2_logger(const ModelInstance *inst, RtStatus status, const char *category,
                        const char *message) {
    const Fmi2Env *env = (const Fmi2Env *)inst->log_env;
    char buf[4200];
    size_t j = 0;
    const char *p;
    if (!env || !env->cb.logger) return;
    /* the FMI 2 logger takes a printf format: escape '%' */
    for (p = message; *p && j + 2 < sizeof buf; p++) {
        if (*p == '%') buf[j++] = '%';
        buf[j++] = *p;
    }
    buf[j] = '\0';
    env->cb.logger(env->cb.componentEnvironment, inst->instance_name, (fmi2Status)status, category, buf);
}

/* ---- common functions --------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    return (fmi2Status)rt_set_debug_logging(INST, "fmi2SetDebugLogging", loggingOn != fmi2False,
                                            nCategories, categories);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Fmi2Env *env;
    ModelInstance *inst;
    (void)visible;
    if (!functions) return NULL;
    env = (Fmi2Env *)calloc(1, sizeof(Fmi2Env));
    if (!env) return NULL;
    env->cb = *functions;
    if (fmuType != fmi2CoSimulation) {
        /* report through a short-lived instance-less message */
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "",
                              fmi2Error, "logStatusError",
                              "fmi2Instantiate: this FMU supports Co-Simulation only (fmuType must be fmi2CoSimulation)");
        free(env);
        return NULL;
    }
    inst = rt_instantiate(2, "fmi2Instantiate", instanceName, fmuGUID, fmuResourceLocation,
                          loggingOn != fmi2False, fmi2_logger, env, true);
    return (fmi2Component)inst;
}

void fmi2FreeInstance(fmi2Component c) { rt_free(INST); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    return (fmi2Status)rt_setup_experiment(INST, "fmi2SetupExperiment", startTime,
                                           stopTimeDefined != fmi2False, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return (fmi2Status)rt_enter_initialization(INST, "fmi2EnterInitializationMode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return (fmi2Status)rt_exit_initialization(INST, "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c) { return (fmi2Status)rt_terminate(INST, "fmi2Terminate"); }

fmi2Status fmi2Reset(fmi2Component c) { return (fmi2Status)rt_reset(INST, "fmi2Reset"); }

/* ---- get / set ---------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return (fmi2Status)rt_get_real(INST, "fmi2GetReal", vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    return (fmi2Status)rt_get_integer(INST, "fmi2GetInteger", vr, nvr, (int32_t *)value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    return (fmi2Status)rt_get_boolean(INST, "fmi2GetBoolean", vr, nvr, value, sizeof(fmi2Boolean));
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    return (fmi2Status)rt_get_string(INST, "fmi2GetString", vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return (fmi2Status)rt_set_real(INST, "fmi2SetReal", vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    return (fmi2Status)rt_set_integer(INST, "fmi2SetInteger", vr, nvr, (const int32_t *)value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    return (fmi2Status)rt_set_boolean(INST, "fmi2SetBoolean", vr, nvr, value, sizeof(fmi2Boolean));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    return (fmi2Status)rt_set_string(INST, "fmi2SetString", vr, nvr, value);
}

/* ---- FMU state ---------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return (fmi2Status)rt_get_fmu_state(INST, "fmi2GetFMUstate", FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    return (fmi2Status)rt_set_fmu_state(INST, "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return (fmi2Status)rt_free_fmu_state(INST, "fmi2FreeFMUstate", FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    return (fmi2Status)rt_serialized_fmu_state_size(INST, "fmi2SerializedFMUstateSize", FMUstate, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    return (fmi2Status)rt_serialize_fmu_state(INST, "fmi2SerializeFMUstate", FMUstate,
                                              (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    return (fmi2Status)rt_deserialize_fmu_state(INST, "fmi2DeSerializeFMUstate",
                                                (const unsigned char *)serializedState, size, FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return (fmi2Status)rt_not_supported(INST, "fmi2GetDirectionalDerivative",
                                        "directional derivatives (providesDirectionalDerivative=false)");
}

/* ---- Co-Simulation ------------------------------------------------------ */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    return (fmi2Status)rt_set_real_input_derivatives(INST, "fmi2SetRealInputDerivatives", vr, nvr,
                                                     (const int32_t *)order, value);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    if (!rt_begin(INST, "fmi2GetRealOutputDerivatives", OP_GET_OUTPUT_DERIVATIVES)) return fmi2Error;
    return (fmi2Status)rt_not_supported(INST, "fmi2GetRealOutputDerivatives",
                                        "output derivatives (maxOutputDerivativeOrder=0)");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi2Status)rt_do_step(INST, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return (fmi2Status)rt_not_supported(INST, "fmi2CancelStep", "asynchronous stepping (canRunAsynchronuously=false)");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    if (!rt_begin(INST, "fmi2GetStatus", OP_GET_STATUS)) return fmi2Error;
    return (fmi2Status)rt_not_supported(INST, "fmi2GetStatus", "fmi2DoStepStatus/fmi2PendingStatus (doStep never returns fmi2Pending)");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (!rt_begin(INST, "fmi2GetRealStatus", OP_GET_STATUS)) return fmi2Error;
    if (rt_null_arg(INST, "fmi2GetRealStatus", "value", value)) return fmi2Error;
    if (s != fmi2LastSuccessfulTime)
        return (fmi2Status)rt_not_supported(INST, "fmi2GetRealStatus", "this status kind");
    *value = INST->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    if (!rt_begin(INST, "fmi2GetIntegerStatus", OP_GET_STATUS)) return fmi2Error;
    return (fmi2Status)rt_not_supported(INST, "fmi2GetIntegerStatus", "integer status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (!rt_begin(INST, "fmi2GetBooleanStatus", OP_GET_STATUS)) return fmi2Error;
    if (rt_null_arg(INST, "fmi2GetBooleanStatus", "value", value)) return fmi2Error;
    if (s != fmi2Terminated)
        return (fmi2Status)rt_not_supported(INST, "fmi2GetBooleanStatus", "this status kind");
    *value = fmi2False; /* the FMU never requests to terminate */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    if (!rt_begin(INST, "fmi2GetStringStatus", OP_GET_STATUS)) return fmi2Error;
    return (fmi2Status)rt_not_supported(INST, "fmi2GetStringStatus", "string status");
}

/* ---- Model Exchange: not supported -------------------------------------- */

#define ME_ONLY(name) return (fmi2Status)rt_not_supported(INST, name, "Model Exchange")

fmi2Status fmi2EnterEventMode(fmi2Component c) { ME_ONLY("fmi2EnterEventMode"); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *fmi2eventInfo) {
    (void)fmi2eventInfo;
    ME_ONLY("fmi2NewDiscreteStates");
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { ME_ONLY("fmi2EnterContinuousTimeMode"); }

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    (void)enterEventMode;
    (void)terminateSimulation;
    ME_ONLY("fmi2CompletedIntegratorStep");
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    (void)time;
    ME_ONLY("fmi2SetTime");
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    (void)x;
    (void)nx;
    ME_ONLY("fmi2SetContinuousStates");
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    (void)derivatives;
    (void)nx;
    ME_ONLY("fmi2GetDerivatives");
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators;
    (void)ni;
    ME_ONLY("fmi2GetEventIndicators");
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    (void)x;
    (void)nx;
    ME_ONLY("fmi2GetContinuousStates");
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    (void)x_nominal;
    (void)nx;
    ME_ONLY("fmi2GetNominalsOfContinuousStates");
}
