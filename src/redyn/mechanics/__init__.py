"""The reduced system dynamic method (paper sections II-III): screw theory, link chains,
loop closures, module dynamics, the virtual-work merge; the machine description
(``mechanism``), its symbolic model (``symbolic``) and the numeric ``Model``."""
