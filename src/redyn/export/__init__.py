"""The model leaves redyn: C for controllers (``c``), LaTeX formulas (``latex``), MuJoCo
(``mjcf``)."""
