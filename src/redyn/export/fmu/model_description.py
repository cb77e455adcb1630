"""modelDescription.xml (FMI 2.0 or 3.0) and, for FMI 3.0, sources/buildDescription.xml
of an exported FMU, from its variable table (``variables.Interface``)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from redyn.export.fmu.variables import UNIT_DEFINITIONS, Interface, Variable

LOG_CATEGORIES = {"logStatusError": "errors: a value the model rejects",
                  "logStatusDiscard": "a co-simulation step that could not be completed "
                                      "(the state stays at its start)",
                  "logStatusWarning": "warnings: a tolerance the FMU cannot use",
                  "logEvents": "the swing brake's switches (time, new state)"}


def _number(x: float) -> str:
    return repr(float(x))


def _flags(**flags) -> dict[str, str]:
    return {k: ("true" if v else "false") if isinstance(v, bool) else str(v)
            for k, v in flags.items()}


def model_description(interface: Interface, fmi_version: int, token: str,
                      model_identifier: str, sources: list[str]) -> str:
    """The modelDescription.xml text; ``sources``: the C files of sources/ to compile
    (listed in the FMI 2.0 SourceFiles elements; FMI 3.0 has buildDescription.xml)."""
    from redyn import __version__

    three = fmi_version == 3
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0" if three else "2.0", "modelName": interface.model_name,
        ("instantiationToken" if three else "guid"): token,
        "description": f"{interface.description}: reduced dynamic model and electro-hydraulic "
                       "drives (eq. 33), exported by redyn",
        "generationTool": f"redyn {__version__}", "variableNamingConvention": "structured",
        **({} if three else {"numberOfEventIndicators": str(event_indicators(interface))})})
    state = _flags(canGetAndSetFMUState=True, canSerializeFMUState=True) if three else \
        _flags(canGetAndSetFMUstate=True, canSerializeFMUstate=True)
    if interface.model_exchange:
        me = ET.SubElement(root, "ModelExchange", {
            "modelIdentifier": model_identifier, **state,
            **(_flags(providesDirectionalDerivatives=True, providesAdjointDerivatives=True,
                      needsCompletedIntegratorStep=False) if three else
               _flags(providesDirectionalDerivative=True,
                      completedIntegratorStepNotNeeded=True))})
        _source_files(me, sources, three)
    if interface.co_simulation:
        cs = ET.SubElement(root, "CoSimulation", {
            "modelIdentifier": model_identifier, **state,
            **_flags(canHandleVariableCommunicationStepSize=True, maxOutputDerivativeOrder=0,
                     **({"hasEventMode": False} if three else {"canInterpolateInputs": False}))})
        _source_files(cs, sources, three)
    _units(root, interface)
    cats = ET.SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES.items():
        ET.SubElement(cats, "Category", {"name": name, "description": text})
    ET.SubElement(root, "DefaultExperiment", {
        "startTime": "0.0", "stopTime": _number(interface.duration), "tolerance": "1e-06",
        "stepSize": "0.01"})
    variables = ET.SubElement(root, "ModelVariables")
    index = {}   # vr -> 1-based position in ModelVariables (FMI 2.0 refers by position)
    for v in interface.variables:
        if v.group == "time" and not three:
            continue
        index[v.vr] = len(index) + 1
        (_variable3 if three else _variable2)(variables, v, index)
    _structure(root, interface, index, three)
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def build_description(model_identifier: str, sources: list[str]) -> str:
    """sources/buildDescription.xml of an FMI 3.0 FMU (C99, libm)."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    config = ET.SubElement(root, "BuildConfiguration", {
        "modelIdentifier": model_identifier,
        "description": "every source in sources/, headers beside them; link libm"})
    files = ET.SubElement(config, "SourceFileSet", {"language": "C99"})
    for name in sources:
        ET.SubElement(files, "SourceFile", {"name": name})
    ET.SubElement(config, "Library", {"name": "m", "external": "true",
                                      "description": "the C math library"})
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _source_files(parent: ET.Element, sources: list[str], three: bool) -> None:
    if three:
        return
    files = ET.SubElement(parent, "SourceFiles")
    for name in sources:
        ET.SubElement(files, "File", {"name": name})


def _units(root: ET.Element, interface: Interface) -> None:
    used = sorted({v.unit for v in interface.variables if v.unit is not None})
    units = ET.SubElement(root, "UnitDefinitions")
    for name in used:
        exponents, displays = UNIT_DEFINITIONS[name]
        unit = ET.SubElement(units, "Unit", {"name": name})
        if exponents:
            ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in exponents.items()})
        for display, factor in displays.items():
            ET.SubElement(unit, "DisplayUnit", {"name": display, "factor": _number(factor)})


def _attributes(v: Variable, index: dict[int, int], three: bool) -> dict[str, str]:
    """The type attributes of a variable (unit, range, start, derivative)."""
    out = {}
    if v.unit is not None:
        out["unit"] = v.unit
        if v.display_unit is not None:
            out["displayUnit"] = v.display_unit
    for key, value in (("min", v.minimum), ("max", v.maximum), ("nominal", v.nominal),
                       ("start", v.start)):
        if value is not None:
            out[key] = _number(value)
    if v.derivative_of is not None:
        out["derivative"] = str(v.derivative_of if three else index[v.derivative_of])
    return out


def _common(v: Variable, three: bool) -> dict[str, str]:
    out = {"name": v.name, "valueReference": str(v.vr), "description": v.description,
           "causality": v.causality}
    if not (three and v.group == "time"):
        out["variability"] = v.variability
    if v.initial is not None and v.causality != "input":
        out["initial"] = v.initial
    return out


def _variable2(parent: ET.Element, v: Variable, index: dict[int, int]) -> None:
    scalar = ET.SubElement(parent, "ScalarVariable", _common(v, False))
    ET.SubElement(scalar, "Real", _attributes(v, index, False))


def event_indicators(interface: Interface) -> int:
    """The event indicators of model exchange (redyn_brake.c): 3 with a swing brake (its
    spool's threshold, the slew speed or the torque needed, the engaging torque), else 0;
    FMI 3.0 declares them as the variables of the group "indicator"."""
    return 3 if interface.group("brake") and interface.model_exchange else 0


def _variable3(parent: ET.Element, v: Variable, index: dict[int, int]) -> None:
    ET.SubElement(parent, "Float64", {**_common(v, True), **_attributes(v, index, True)})


def _structure(root: ET.Element, interface: Interface, index: dict[int, int],
               three: bool) -> None:
    """Outputs and derivatives with their dependencies (states and inputs), then the
    initial unknowns (outputs, states, derivatives: calculated from the parameters)."""
    ref = (lambda vr: str(vr)) if three else (lambda vr: str(index[vr]))
    key = "valueReference" if three else "index"
    structure = ET.SubElement(root, "ModelStructure")

    def unknown(parent, tag, vr, with_dependencies=True):
        attrs = {key: ref(vr)}
        if with_dependencies:
            attrs["dependencies"] = " ".join(ref(d) for d in interface.dependencies[vr])
        ET.SubElement(parent, tag, attrs)

    outputs, derivatives = interface.group("output"), interface.group("derivative")
    brake = [v.vr for v in interface.group("brake")]   # discrete: no continuous dependency
    initial = sorted(brake + [v.vr for v in outputs] + [v.vr for v in interface.group("state")]
                     + [v.vr for v in derivatives], key=lambda vr: index[vr])
    if three:
        for v in outputs:
            unknown(structure, "Output", v.vr)
        for vr in brake:
            ET.SubElement(structure, "Output", {key: ref(vr), "dependencies": ""})
        for v in derivatives:
            unknown(structure, "ContinuousStateDerivative", v.vr)
        for vr in initial:
            unknown(structure, "InitialUnknown", vr, with_dependencies=False)
        for v in interface.group("indicator"):   # depend on all (no dependencies given)
            ET.SubElement(structure, "EventIndicator", {key: ref(v.vr)})
        return
    for tag, items in (("Outputs", [v.vr for v in outputs]),
                       ("Derivatives", [v.vr for v in derivatives])):
        group = ET.SubElement(structure, tag)
        for vr in items:
            unknown(group, "Unknown", vr)
        if tag == "Outputs":
            for vr in brake:
                ET.SubElement(group, "Unknown", {key: ref(vr), "dependencies": ""})
    group = ET.SubElement(structure, "InitialUnknowns")
    for vr in initial:
        unknown(group, "Unknown", vr, with_dependencies=False)
