"""The electro-hydraulic machine as a state-space system (eq. 33) and its simulation:
the system, the valve inputs, the integrators' driver, the run's events and results."""
