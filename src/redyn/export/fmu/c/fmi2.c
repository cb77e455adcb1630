/* fmi2.c: the FMI 2.0 interface of a redyn FMU (model exchange and co-simulation) over
 * the version-independent core redyn_fmu.c. Every function of fmi2Functions.h is
 * defined; what the FMU does not offer (integer, boolean and string variables, input
 * interpolation, output derivatives, asynchronous steps) returns fmi2Error with a
 * message. Memory comes from the importer's allocateMemory; nothing is global.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "redyn_fmu.h"

typedef struct {
  rf_instance core;
  fmi2CallbackFunctions cb;   /* a copy: the importer's struct need not outlive the call */
  char* name;
  fmi2Type type;
} Fmi2Instance;

static fmi2Status status_of(int status) {
  return status == RF_OK ? fmi2OK : status == RF_WARNING ? fmi2Warning
         : status == RF_DISCARD ? fmi2Discard : fmi2Error;
}

static void log_fmi2(void* owner, int status, const char* category, const char* message) {
  const Fmi2Instance* c = (const Fmi2Instance*)owner;
  char text[2100];
  size_t i, k = 0;
  if (c->cb.logger == NULL) return;
  for (i = 0; message[i] != '\0' && k + 2 < sizeof text; ++i) {   /* the message is a format */
    if (message[i] == '%') text[k++] = '%';
    text[k++] = message[i];
  }
  text[k] = '\0';
  c->cb.logger(c->cb.componentEnvironment, c->name,
               status_of(status),
               category, text);
}

#define INSTANCE(c) Fmi2Instance* c = (Fmi2Instance*)component; if (c == NULL) return fmi2Error
#define CORE (&c->core)

static fmi2Status refuse(Fmi2Instance* c, const char* what) {
  rf_message(CORE, RF_ERROR, "%s", what);
  return fmi2Error;
}

static int is_kind(Fmi2Instance* c, fmi2Type type, const char* function) {
  if (c->type == type) return 1;
  rf_message(CORE, RF_ERROR, "%s is for %s instances; this one is %s", function,
             type == fmi2ModelExchange ? "model-exchange" : "co-simulation",
             c->type == fmi2ModelExchange ? "model exchange" : "co-simulation");
  return 0;
}

/* ------------------------------------------------------------------ common functions */

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions* functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
  Fmi2Instance* c;
  const char* problem;
  (void)fmuResourceLocation;
  (void)visible;
  if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL)
    return NULL;
  if (instanceName == NULL) instanceName = RF_MODEL_NAME;
  problem = rf_instantiation_problem(fmuGUID, fmuType == fmi2ModelExchange, "the GUID does "
                                     "not match this FMU's modelDescription.xml (" RF_TOKEN ")");
  if (problem != NULL) {
    if (functions->logger != NULL)
      functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                        "logStatusError", problem);
    return NULL;
  }
  c = (Fmi2Instance*)functions->allocateMemory(1, sizeof(Fmi2Instance));
  if (c == NULL) return NULL;
  c->cb = *functions;
  c->type = fmuType;
  c->name = (char*)functions->allocateMemory(strlen(instanceName) + 1, 1);
  if (c->name == NULL) {
    functions->freeMemory(c);
    return NULL;
  }
  strcpy(c->name, instanceName);
  rf_init(CORE, log_fmi2, c, loggingOn);
  return c;
}

void fmi2FreeInstance(fmi2Component component) {
  Fmi2Instance* c = (Fmi2Instance*)component;
  fmi2CallbackFreeMemory release;
  if (c == NULL) return;
  release = c->cb.freeMemory;
  release(c->name);
  release(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component component, fmi2Boolean loggingOn,
                               size_t nCategories, const fmi2String categories[]) {
  INSTANCE(c);
  (void)nCategories;
  (void)categories;
  c->core.logging_on = loggingOn;
  return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component component, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
  INSTANCE(c);
  (void)stopTimeDefined;
  (void)stopTime;
  rf_set_time(CORE, startTime);
  return toleranceDefined ? status_of(rf_propose_tolerance(CORE, tolerance)) : fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component component) {
  INSTANCE(c);
  c->core.v.phase = RF_INITIALIZATION;
  return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component component) {
  INSTANCE(c);
  return status_of(rf_exit_initialization(CORE));
}

fmi2Status fmi2Terminate(fmi2Component component) {
  INSTANCE(c);
  c->core.v.phase = RF_TERMINATED;
  return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component component) {
  INSTANCE(c);
  rf_reset(CORE);
  return fmi2OK;
}

/* ------------------------------------------------------------------ values */

fmi2Status fmi2GetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
  size_t i;
  int status;
  INSTANCE(c);
  for (i = 0; i < nvr; ++i) {
    if (vr[i] == RF_VR_TIME) return refuse(c, "no variable has the value reference 0");
    if ((status = rf_get(CORE, vr[i], &value[i])) != RF_OK) return status_of(status);
  }
  return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
  size_t i;
  INSTANCE(c);
  for (i = 0; i < nvr; ++i)
    if (rf_set(CORE, vr[i], value[i]) != RF_OK) return fmi2Error;
  return fmi2OK;
}

#define NO_VARIABLES(function, type, qualifier)                                          \
  fmi2Status function(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, \
                      qualifier type value[]) {                                          \
    INSTANCE(c);                                                                         \
    (void)vr;                                                                            \
    (void)value;                                                                         \
    return nvr == 0 ? fmi2OK : refuse(c, #function ": the FMU has Real variables only");  \
  }
NO_VARIABLES(fmi2GetInteger, fmi2Integer, )
NO_VARIABLES(fmi2GetBoolean, fmi2Boolean, )
NO_VARIABLES(fmi2GetString, fmi2String, )
NO_VARIABLES(fmi2SetInteger, fmi2Integer, const)
NO_VARIABLES(fmi2SetBoolean, fmi2Boolean, const)
NO_VARIABLES(fmi2SetString, fmi2String, const)

/* ------------------------------------------------------------------ FMU states */

fmi2Status fmi2GetFMUstate(fmi2Component component, fmi2FMUstate* FMUstate) {
  INSTANCE(c);
  if (*FMUstate == NULL) *FMUstate = c->cb.allocateMemory(1, sizeof(rf_values));
  if (*FMUstate == NULL) return refuse(c, "out of memory for an FMU state");
  memcpy(*FMUstate, &c->core.v, sizeof(rf_values));
  return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component component, fmi2FMUstate FMUstate) {
  INSTANCE(c);
  if (FMUstate == NULL) return refuse(c, "fmi2SetFMUstate: no FMU state given");
  memcpy(&c->core.v, FMUstate, sizeof(rf_values));
  return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component component, fmi2FMUstate* FMUstate) {
  INSTANCE(c);
  if (FMUstate != NULL && *FMUstate != NULL) {
    c->cb.freeMemory(*FMUstate);
    *FMUstate = NULL;
  }
  return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component component, fmi2FMUstate FMUstate,
                                      size_t* size) {
  INSTANCE(c);
  (void)FMUstate;
  *size = rf_serialized_size();
  return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component component, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
  INSTANCE(c);
  if (FMUstate == NULL || size < rf_serialized_size())
    return refuse(c, "fmi2SerializeFMUstate: no FMU state, or too small a buffer");
  rf_serialize((const rf_values*)FMUstate, (unsigned char*)serializedState);
  return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component component, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate* FMUstate) {
  rf_values state;
  INSTANCE(c);
  if (rf_deserialize(CORE, (const unsigned char*)serializedState, size, &state) != RF_OK)
    return fmi2Error;
  if (fmi2GetFMUstate(component, FMUstate) != fmi2OK) return fmi2Error;
  memcpy(*FMUstate, &state, sizeof state);
  return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component component,
                                        const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
  INSTANCE(c);
  return status_of(rf_derivative(CORE, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown,
                                 dvUnknown, 0));
}

/* ------------------------------------------------------------------ model exchange */

fmi2Status fmi2EnterEventMode(fmi2Component component) {
  INSTANCE(c);
  return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component component, fmi2EventInfo* info) {
  int changed = 0, status;
  INSTANCE(c);
  status = rf_brake_event(CORE, &changed);       /* the swing brake's rule (redyn_brake.c) */
  info->newDiscreteStatesNeeded = changed ? fmi2True : fmi2False;
  info->terminateSimulation = fmi2False;
  info->nominalsOfContinuousStatesChanged = fmi2False;
  info->valuesOfContinuousStatesChanged = changed ? fmi2True : fmi2False;
  info->nextEventTimeDefined = fmi2False;
  info->nextEventTime = 0;
  return status_of(status);
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component component) {
  INSTANCE(c);
  return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component component,
                                       fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean* enterEventMode,
                                       fmi2Boolean* terminateSimulation) {
  INSTANCE(c);
  (void)noSetFMUStatePriorToCurrentPoint;
  *enterEventMode = fmi2False;
  *terminateSimulation = fmi2False;
  return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component component, fmi2Real time) {
  INSTANCE(c);
  return status_of(rf_set_time(CORE, time));
}

fmi2Status fmi2SetContinuousStates(fmi2Component component, const fmi2Real x[], size_t nx) {
  INSTANCE(c);
  if (!is_kind(c, fmi2ModelExchange, "fmi2SetContinuousStates")) return fmi2Error;
  return status_of(rf_set_states(CORE, x, nx));
}

fmi2Status fmi2GetDerivatives(fmi2Component component, fmi2Real derivatives[], size_t nx) {
  INSTANCE(c);
  return status_of(rf_get_derivatives(CORE, derivatives, nx));
}

fmi2Status fmi2GetEventIndicators(fmi2Component component, fmi2Real eventIndicators[],
                                  size_t ni) {
  INSTANCE(c);
  if (ni != RF_N_EVENTS) return refuse(c, "fmi2GetEventIndicators: not the FMU's "
                                       "numberOfEventIndicators");
  return ni == 0 ? fmi2OK : status_of(rf_brake_indicators(CORE, eventIndicators));
}

fmi2Status fmi2GetContinuousStates(fmi2Component component, fmi2Real x[], size_t nx) {
  INSTANCE(c);
  return status_of(rf_get_states(CORE, x, nx));
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component component, fmi2Real x_nominal[],
                                             size_t nx) {
  INSTANCE(c);
  return status_of(rf_get_nominals(CORE, x_nominal, nx));
}

/* ------------------------------------------------------------------ co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component component, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
  INSTANCE(c);
  (void)vr; (void)nvr; (void)order; (void)value;
  return refuse(c, "the FMU holds its inputs over a communication step and cannot "
                "interpolate them (canInterpolateInputs = false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component component, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
  INSTANCE(c);
  (void)vr; (void)nvr; (void)order; (void)value;
  return refuse(c, "the FMU provides no output derivatives (maxOutputDerivativeOrder = 0)");
}

fmi2Status fmi2DoStep(fmi2Component component, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
  INSTANCE(c);
  (void)noSetFMUStatePriorToCurrentCommunicationPoint;
  if (!is_kind(c, fmi2CoSimulation, "fmi2DoStep")) return fmi2Error;
  return status_of(rf_do_step(CORE, currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component component) {
  INSTANCE(c);
  return refuse(c, "fmi2DoStep always completes: there is no step to cancel");
}

fmi2Status fmi2GetStatus(fmi2Component component, const fmi2StatusKind s, fmi2Status* value) {
  INSTANCE(c);
  if (s != fmi2DoStepStatus) return refuse(c, "fmi2GetStatus: only fmi2DoStepStatus");
  *value = fmi2OK;
  return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component component, const fmi2StatusKind s, fmi2Real* value) {
  INSTANCE(c);
  if (s != fmi2LastSuccessfulTime) return refuse(c, "fmi2GetRealStatus: only "
                                                 "fmi2LastSuccessfulTime");
  *value = c->core.v.time;
  return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component component, const fmi2StatusKind s,
                                fmi2Integer* value) {
  INSTANCE(c);
  (void)s; (void)value;
  return refuse(c, "fmi2GetIntegerStatus: no integer status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component component, const fmi2StatusKind s,
                                fmi2Boolean* value) {
  INSTANCE(c);
  if (s != fmi2Terminated) return refuse(c, "fmi2GetBooleanStatus: only fmi2Terminated");
  *value = fmi2False;
  return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component component, const fmi2StatusKind s,
                               fmi2String* value) {
  INSTANCE(c);
  (void)s; (void)value;
  return refuse(c, "fmi2GetStringStatus: no string status");
}
