"""The paper's section V: measured runs, Kalman velocity estimation, the synthetic rig,
the sensitivities, identification of the hydraulic parameters, designed identification
experiments, validation, reports."""
