/* fmi3_absent.c: the functions of fmi3Functions.h for what a redyn FMU does not offer:
 * variables of types other than Float64, Binary variables, clocks and their intervals and
 * shifts, structural parameters (configuration mode), per-element dependencies, output
 * derivatives and scheduled execution. Each returns fmi3Error with a message naming the
 * function (or succeeds trivially for zero values).
 */
#include <stddef.h>

#include "fmi3_instance.h"

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName,
                                               fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
  (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
  (void)loggingOn; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
  if (logMessage != NULL)
    logMessage(instanceEnvironment, fmi3Error, "logStatusError",
               "this FMU offers model exchange and co-simulation, not scheduled execution");
  return NULL;
}

/* Variables of the other types: there are none. */
#define NO_VARIABLES(function, type, qualifier)                                               \
  fmi3Status function(fmi3Instance instance, const fmi3ValueReference valueReferences[],      \
                      size_t nValueReferences, qualifier type values[], size_t nValues) {     \
    INSTANCE(c);                                                                              \
    (void)valueReferences; (void)values; (void)nValues;                                       \
    return nValueReferences == 0 ? fmi3OK : rf3_refuse(c, #function ": the FMU has "          \
                                                       "Float64 variables only");             \
  }
NO_VARIABLES(fmi3GetFloat32, fmi3Float32, )
NO_VARIABLES(fmi3GetInt8, fmi3Int8, )
NO_VARIABLES(fmi3GetUInt8, fmi3UInt8, )
NO_VARIABLES(fmi3GetInt16, fmi3Int16, )
NO_VARIABLES(fmi3GetUInt16, fmi3UInt16, )
NO_VARIABLES(fmi3GetInt32, fmi3Int32, )
NO_VARIABLES(fmi3GetUInt32, fmi3UInt32, )
NO_VARIABLES(fmi3GetInt64, fmi3Int64, )
NO_VARIABLES(fmi3GetUInt64, fmi3UInt64, )
NO_VARIABLES(fmi3GetBoolean, fmi3Boolean, )
NO_VARIABLES(fmi3GetString, fmi3String, )
NO_VARIABLES(fmi3SetFloat32, fmi3Float32, const)
NO_VARIABLES(fmi3SetInt8, fmi3Int8, const)
NO_VARIABLES(fmi3SetUInt8, fmi3UInt8, const)
NO_VARIABLES(fmi3SetInt16, fmi3Int16, const)
NO_VARIABLES(fmi3SetUInt16, fmi3UInt16, const)
NO_VARIABLES(fmi3SetInt32, fmi3Int32, const)
NO_VARIABLES(fmi3SetUInt32, fmi3UInt32, const)
NO_VARIABLES(fmi3SetInt64, fmi3Int64, const)
NO_VARIABLES(fmi3SetUInt64, fmi3UInt64, const)
NO_VARIABLES(fmi3SetBoolean, fmi3Boolean, const)
NO_VARIABLES(fmi3SetString, fmi3String, const)

/* Binary variables and clocks: none either (what: the message; unused: the parameters cast
 * to void). */
#define NONE_OF(what, unused) \
  INSTANCE(c); unused; return nValueReferences == 0 ? fmi3OK : rf3_refuse(c, what)
fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[],
                         size_t nValues) {
  NONE_OF("fmi3GetBinary: no Binary variables",
          ((void)valueReferences, (void)valueSizes, (void)values, (void)nValues));
}
fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
  NONE_OF("fmi3SetBinary: no Binary variables",
          ((void)valueReferences, (void)valueSizes, (void)values, (void)nValues));
}
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[]) {
  NONE_OF("fmi3GetClock: the FMU has no clocks",
          ((void)valueReferences, (void)values));
}
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[]) {
  NONE_OF("fmi3SetClock: the FMU has no clocks",
          ((void)valueReferences, (void)values));
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t* nDependencies) {
  INSTANCE(c);
  (void)valueReference; (void)nDependencies;
  return rf3_refuse(c, "no per-element dependencies: see ModelStructure in modelDescription.xml");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
  INSTANCE(c);
  (void)dependent; (void)elementIndicesOfDependent; (void)independents;
  (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
  return rf3_refuse(c, "no per-element dependencies: see ModelStructure in modelDescription.xml");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance,
                                    const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues) {
  INSTANCE(c);
  (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
  return rf3_refuse(c, "the FMU provides no output derivatives (maxOutputDerivativeOrder = 0)");
}

/* ------------------------------------------------------------------ configuration, clock timing */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
  INSTANCE(c);
  return rf3_refuse(c, "the FMU has no structural parameters (no configuration mode)");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
  INSTANCE(c);
  return rf3_refuse(c, "the FMU has no structural parameters (no configuration mode)");
}

/* The functions of clock timing: call's name, its parameters cast to void (unused). */
#define NO_CLOCKS(call, unused) \
  { INSTANCE(c); unused; return rf3_refuse(c, #call ": the FMU has no clocks"); }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t n, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
  NO_CLOCKS(fmi3GetIntervalDecimal, ((void)vr, (void)n, (void)intervals, (void)qualifiers))
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t n, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
  NO_CLOCKS(fmi3GetIntervalFraction,
            ((void)vr, (void)n, (void)counters, (void)resolutions, (void)qualifiers))
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                               fmi3Float64 shifts[])
  NO_CLOCKS(fmi3GetShiftDecimal, ((void)vr, (void)n, (void)shifts))
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
  NO_CLOCKS(fmi3GetShiftFraction, ((void)vr, (void)n, (void)counters, (void)resolutions))
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t n, const fmi3Float64 intervals[])
  NO_CLOCKS(fmi3SetIntervalDecimal, ((void)vr, (void)n, (void)intervals))
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t n, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
  NO_CLOCKS(fmi3SetIntervalFraction, ((void)vr, (void)n, (void)counters, (void)resolutions))
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                               const fmi3Float64 shifts[])
  NO_CLOCKS(fmi3SetShiftDecimal, ((void)vr, (void)n, (void)shifts))
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
  NO_CLOCKS(fmi3SetShiftFraction, ((void)vr, (void)n, (void)counters, (void)resolutions))
fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
  NO_CLOCKS(fmi3ActivateModelPartition, ((void)clockReference, (void)activationTime))
