"""FMU export (FMI 2.0 and 3.0): ``export_fmu(model, "machine.fmu", fmi_version, kind)``.

variables.py holds the FMU's variable table, functions.py the CasADi functions beyond
``redyn codegen``'s (rest state, outputs, Jacobian), csource.py the C sources,
model_description.py the XML, package.py compiling and zipping; c/ holds the static C
(the core and the FMI 2.0 / 3.0 layers), ../fmi/ the standard's headers.
"""

from redyn.export.fmu.package import FmuBuild, build_fmu, export_fmu

__all__ = ["FmuBuild", "build_fmu", "export_fmu"]
