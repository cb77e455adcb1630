/* fmi_harness.c: an FMI 2.0 co-simulation master in C, the loop a controller integrator
 * writes around an FMU (benchmarks/bench_fmu.py): instantiate, set rtol, initialise, then
 * per communication step fmi2SetReal(u_k), fmi2DoStep(t_k, h), fmi2GetReal(outputs). No
 * Python between the calls: the figure is the FMU's own cost per step.
 *
 * Built by bench_fmu.py (cc -O2 -shared -fPIC fmi_harness.c -ldl) and called once through
 * ctypes. Includes only the FMI 2.0 headers shipped with redyn (export/fmi).
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
  (void)env; (void)name; (void)category;
  if (status != fmi2OK) fprintf(stderr, "fmi_harness: FMU says (%d): %s\n", (int)status, message);
}

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

#define LOAD(type, name) type name = (type)dlsym(lib, #name); if (name == NULL) return 11

/* Runs n_steps steps of h s: u_table (n_steps x n_u, row-major) set at each point, the
 * outputs y (n_steps + 1 x n_y) read at each; seconds[0] the loop's wall time, seconds[1]
 * the time inside fmi2DoStep alone. Returns 0, 10 (library not loaded), 11 (a function
 * missing), 12 (instantiate failed) or 20 + the fmi2Status of the first failing call. */
int fmi_harness_run(const char* library, const char* guid, const char* resources,
                    unsigned vr_rtol, double rtol, int n_u, const unsigned* vr_u,
                    const double* u_table, int n_y, const unsigned* vr_y, double* y,
                    long n_steps, double h, double* seconds) {
  void* lib = dlopen(library, RTLD_NOW | RTLD_LOCAL);
  fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
  fmi2Component c;
  fmi2Status s;
  double start, step_time = 0, t0;
  long k;
  if (lib == NULL) { fprintf(stderr, "fmi_harness: %s\n", dlerror()); return 10; }
  {
    LOAD(fmi2InstantiateTYPE*, fmi2Instantiate);
    LOAD(fmi2SetupExperimentTYPE*, fmi2SetupExperiment);
    LOAD(fmi2EnterInitializationModeTYPE*, fmi2EnterInitializationMode);
    LOAD(fmi2ExitInitializationModeTYPE*, fmi2ExitInitializationMode);
    LOAD(fmi2SetRealTYPE*, fmi2SetReal);
    LOAD(fmi2GetRealTYPE*, fmi2GetReal);
    LOAD(fmi2DoStepTYPE*, fmi2DoStep);
    LOAD(fmi2TerminateTYPE*, fmi2Terminate);
    LOAD(fmi2FreeInstanceTYPE*, fmi2FreeInstance);
    c = fmi2Instantiate("harness", fmi2CoSimulation, guid, resources, &cb, fmi2False,
                        fmi2False);
    if (c == NULL) { dlclose(lib); return 12; }
#define CALL(e) if ((s = (e)) != fmi2OK) { fmi2FreeInstance(c); dlclose(lib); return 20 + (int)s; }
    CALL(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CALL(fmi2SetReal(c, &vr_rtol, 1, &rtol));
    CALL(fmi2EnterInitializationMode(c));
    CALL(fmi2ExitInitializationMode(c));
    start = now();
    CALL(fmi2GetReal(c, vr_y, (size_t)n_y, y));
    for (k = 0; k < n_steps; ++k) {
      CALL(fmi2SetReal(c, vr_u, (size_t)n_u, u_table + k * n_u));
      t0 = now();
      CALL(fmi2DoStep(c, k * h, h, fmi2True));
      step_time += now() - t0;
      CALL(fmi2GetReal(c, vr_y, (size_t)n_y, y + (k + 1) * n_y));
    }
    seconds[0] = now() - start;
    seconds[1] = step_time;
    fmi2Terminate(c);
    fmi2FreeInstance(c);
#undef CALL
  }
  dlclose(lib);
  return 0;
}
