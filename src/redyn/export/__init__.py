"""The model leaves redyn: C for controllers (``c``), LaTeX formulas (``latex``), MuJoCo
(``mjcf``), Functional Mock-up Units for Simulink, Modelica tools and FMPy (``fmu``)."""
