/* fmi3.c: the FMI 3.0 interface of a redyn FMU (model exchange and co-simulation) over
 * the version-independent core redyn_fmu.c: instantiation, the life cycle, Float64
 * values, FMU states, partial derivatives, model exchange (with the swing brake's event
 * indicators and discrete update) and doStep. What the FMU does not offer (other types,
 * clocks, structural parameters, scheduled execution, output derivatives) is in
 * fmi3_absent.c. Nothing is global: instances run side by side.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3_instance.h"

static fmi3Status status_of(int status) {
  return status == RF_OK ? fmi3OK : status == RF_WARNING ? fmi3Warning
         : status == RF_DISCARD ? fmi3Discard : fmi3Error;
}

static void log_fmi3(void* owner, int status, const char* category, const char* message) {
  const Fmi3Instance* c = (const Fmi3Instance*)owner;
  if (c->log_message != NULL)
    c->log_message(c->environment,
                   status_of(status),
                   category, message);
}

fmi3Status rf3_refuse(Fmi3Instance* c, const char* what) {
  rf_message(CORE, RF_ERROR, "%s", what);
  return fmi3Error;
}

static Fmi3Instance* instantiate(fmi3String name, fmi3String token, int model_exchange,
                                 fmi3Boolean loggingOn, fmi3InstanceEnvironment environment,
                                 fmi3LogMessageCallback logMessage) {
  Fmi3Instance* c;
  const char* problem = rf_instantiation_problem(token, model_exchange, "the instantiation "
                                                 "token does not match this FMU's "
                                                 "modelDescription.xml (" RF_TOKEN ")");
  (void)name;
  if (problem != NULL) {
    if (logMessage != NULL) logMessage(environment, fmi3Error, "logStatusError", problem);
    return NULL;
  }
  c = (Fmi3Instance*)calloc(1, sizeof(Fmi3Instance));
  if (c == NULL) return NULL;
  c->environment = environment;
  c->log_message = logMessage;
  c->model_exchange = model_exchange;
  rf_init(CORE, log_fmi3, c, loggingOn);
  return c;
}

/* ------------------------------------------------------------------ common functions */

const char* fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                               size_t nCategories, const fmi3String categories[]) {
  INSTANCE(c);
  (void)nCategories; (void)categories;
  c->core.logging_on = loggingOn;
  return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
  (void)resourcePath; (void)visible;
  return instantiate(instanceName, instantiationToken, 1, loggingOn, instanceEnvironment,
                     logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
  (void)resourcePath; (void)visible; (void)eventModeUsed; (void)earlyReturnAllowed;
  (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
  return instantiate(instanceName, instantiationToken, 0, loggingOn, instanceEnvironment,
                     logMessage);
}

void fmi3FreeInstance(fmi3Instance instance) {
  free(instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
  INSTANCE(c);
  (void)stopTimeDefined; (void)stopTime;
  rf_set_time(CORE, startTime);
  c->core.v.phase = RF_INITIALIZATION;
  return toleranceDefined ? status_of(rf_propose_tolerance(CORE, tolerance)) : fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
  INSTANCE(c);
  return status_of(rf_exit_initialization(CORE));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
  INSTANCE(c);
  return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
  INSTANCE(c);
  c->core.v.phase = RF_TERMINATED;
  return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
  INSTANCE(c);
  rf_reset(CORE);
  return fmi3OK;
}

/* ------------------------------------------------------------------ values */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
  size_t i;
  int status;
  INSTANCE(c);
  if (nValues != nValueReferences) return rf3_refuse(c, "fmi3GetFloat64: the variables are "
                                                 "scalars, nValues must be nValueReferences");
  for (i = 0; i < nValueReferences; ++i)
    if ((status = rf_get(CORE, valueReferences[i], &values[i])) != RF_OK) return status_of(status);
  return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
  size_t i;
  INSTANCE(c);
  if (nValues != nValueReferences) return rf3_refuse(c, "fmi3SetFloat64: the variables are "
                                                 "scalars, nValues must be nValueReferences");
  for (i = 0; i < nValueReferences; ++i)
    if (rf_set(CORE, valueReferences[i], values[i]) != RF_OK) return fmi3Error;
  return fmi3OK;
}

/* ------------------------------------------------------------------ FMU states */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState* FMUState) {
  INSTANCE(c);
  if (*FMUState == NULL) *FMUState = malloc(sizeof(rf_values));
  if (*FMUState == NULL) return rf3_refuse(c, "out of memory for an FMU state");
  memcpy(*FMUState, &c->core.v, sizeof(rf_values));
  return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
  INSTANCE(c);
  if (FMUState == NULL) return rf3_refuse(c, "fmi3SetFMUState: no FMU state given");
  memcpy(&c->core.v, FMUState, sizeof(rf_values));
  return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState* FMUState) {
  INSTANCE(c);
  if (FMUState != NULL) {
    free(*FMUState);
    *FMUState = NULL;
  }
  return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState,
                                      size_t* size) {
  INSTANCE(c);
  (void)FMUState;
  *size = rf_serialized_size();
  return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
  INSTANCE(c);
  if (FMUState == NULL || size < rf_serialized_size())
    return rf3_refuse(c, "fmi3SerializeFMUState: no FMU state, or too small a buffer");
  rf_serialize((const rf_values*)FMUState, (unsigned char*)serializedState);
  return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState* FMUState) {
  rf_values state;
  INSTANCE(c);
  if (rf_deserialize(CORE, (const unsigned char*)serializedState, size, &state) != RF_OK)
    return fmi3Error;
  *FMUState = malloc(sizeof(rf_values));
  if (*FMUState == NULL) return rf3_refuse(c, "out of memory for an FMU state");
  memcpy(*FMUState, &state, sizeof state);
  return fmi3OK;
}

/* ------------------------------------------------------------------ partial derivatives */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
  INSTANCE(c);
  if (nSeed != nKnowns || nSensitivity != nUnknowns)
    return rf3_refuse(c, "fmi3GetDirectionalDerivative: nSeed must be nKnowns and nSensitivity "
                  "nUnknowns");
  return status_of(rf_derivative(CORE, unknowns, nUnknowns, knowns, nKnowns, seed,
                                 sensitivity, 0));
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
  INSTANCE(c);
  if (nSeed != nUnknowns || nSensitivity != nKnowns)
    return rf3_refuse(c, "fmi3GetAdjointDerivative: nSeed must be nUnknowns and nSensitivity "
                  "nKnowns");
  return status_of(rf_derivative(CORE, unknowns, nUnknowns, knowns, nKnowns, seed,
                                 sensitivity, 1));
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
  INSTANCE(c);
  return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean* discreteStatesNeedUpdate,
                                    fmi3Boolean* terminateSimulation,
                                    fmi3Boolean* nominalsOfContinuousStatesChanged,
                                    fmi3Boolean* valuesOfContinuousStatesChanged,
                                    fmi3Boolean* nextEventTimeDefined,
                                    fmi3Float64* nextEventTime) {
  int changed = 0, status;
  INSTANCE(c);
  status = rf_brake_event(CORE, &changed);       /* the swing brake's rule (redyn_brake.c) */
  *discreteStatesNeedUpdate = changed ? fmi3True : fmi3False;
  *terminateSimulation = fmi3False;
  *nominalsOfContinuousStatesChanged = fmi3False;
  *valuesOfContinuousStatesChanged = changed ? fmi3True : fmi3False;
  *nextEventTimeDefined = fmi3False;
  *nextEventTime = 0;
  return status_of(status);
}

/* ------------------------------------------------------------------ model exchange */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
  INSTANCE(c);
  return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean* enterEventMode,
                                       fmi3Boolean* terminateSimulation) {
  INSTANCE(c);
  (void)noSetFMUStatePriorToCurrentPoint;
  *enterEventMode = fmi3False;
  *terminateSimulation = fmi3False;
  return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
  INSTANCE(c);
  return status_of(rf_set_time(CORE, time));
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
  INSTANCE(c);
  if (!c->model_exchange) return rf3_refuse(c, "fmi3SetContinuousStates is for model exchange");
  return status_of(rf_set_states(CORE, continuousStates, nContinuousStates));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
  INSTANCE(c);
  return status_of(rf_get_derivatives(CORE, derivatives, nContinuousStates));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators) {
  INSTANCE(c);
  if (nEventIndicators != RF_N_EVENTS)
    return rf3_refuse(c, "fmi3GetEventIndicators: not the FMU's number of event indicators");
  return nEventIndicators == 0 ? fmi3OK : status_of(rf_brake_indicators(CORE, eventIndicators));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
  INSTANCE(c);
  return status_of(rf_get_states(CORE, continuousStates, nContinuousStates));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
  INSTANCE(c);
  return status_of(rf_get_nominals(CORE, nominals, nContinuousStates));
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t* nEventIndicators) {
  INSTANCE(c);
  *nEventIndicators = RF_N_EVENTS;
  return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t* nContinuousStates) {
  INSTANCE(c);
  *nContinuousStates = RF_N_Z;
  return fmi3OK;
}

/* ------------------------------------------------------------------ co-simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
  INSTANCE(c);
  return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean* eventHandlingNeeded, fmi3Boolean* terminateSimulation,
                      fmi3Boolean* earlyReturn, fmi3Float64* lastSuccessfulTime) {
  int status;
  INSTANCE(c);
  (void)noSetFMUStatePriorToCurrentPoint;
  if (c->model_exchange) return rf3_refuse(c, "fmi3DoStep is for co-simulation instances");
  status = rf_do_step(CORE, currentCommunicationPoint, communicationStepSize);
  *eventHandlingNeeded = fmi3False;
  *terminateSimulation = fmi3False;
  *earlyReturn = fmi3False;
  *lastSuccessfulTime = c->core.v.time;
  return status_of(status);
}
