"""The compilers: CasADi functions to C, compiled with the system compiler, cached on disk,
called through ctypes (``function``), and redyn's BDF integrator in C (``bdf``). Nothing
here knows a machine; ``plant.compile`` is the one place that compiles one."""
