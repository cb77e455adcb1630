/* fmi3_instance.h: an FMI 3.0 instance of a redyn FMU, shared by fmi3.c and fmi3_absent.c:
 * the core's instance (redyn_fmu.h) with the importer's environment and logger.
 */
#ifndef REDYN_FMI3_INSTANCE_H
#define REDYN_FMI3_INSTANCE_H

#include "fmi3Functions.h"
#include "redyn_fmu.h"

typedef struct {
  rf_instance core;
  fmi3InstanceEnvironment environment;
  fmi3LogMessageCallback log_message;
  int model_exchange;          /* else co-simulation */
} Fmi3Instance;

/* Fmi3Instance* c from the function's argument `instance`; fmi3Error where it is NULL. */
#define INSTANCE(c) Fmi3Instance* c = (Fmi3Instance*)instance; if (c == NULL) return fmi3Error
#define CORE (&c->core)

/* Log `what` as an error of instance c (fmi3.c) and return fmi3Error. */
fmi3Status rf3_refuse(Fmi3Instance* c, const char* what);

#endif /* REDYN_FMI3_INSTANCE_H */
