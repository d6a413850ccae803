"""``modelDescription.xml`` (FMI 2.0) of a crane's FMU, written with :mod:`xml.etree.ElementTree`.

The variables are those of :meth:`FmuModel.variables
<gantrylab.interop.fmu.spec.FmuModel.variables>`, by value reference:

- states: ``causality="output"``, continuous, ``initial="exact"`` (their start
  values are the initial state);
- derivatives ``der(NAME)``: local, continuous, calculated, each naming its state;
- inputs: continuous, start 0;
- parameters: ``variability="fixed"``, their start values the crane's;
- outputs (the energy): continuous, calculated.

The model structure lists every output, every derivative (in the order of the
continuous-state vector) and, as initial unknowns, the derivatives and the
calculated outputs, each with the states and inputs it depends on (and, as an
initial unknown, the parameters too), read from the expressions
(:meth:`FmuModel.dependencies <gantrylab.interop.fmu.spec.FmuModel.dependencies>`):
a state output depends on itself only, so no output feeds an input straight
through and an importer sees no algebraic loop in a closed loop around the crane.
Every unit is defined in ``UnitDefinitions`` by its SI base units
(:func:`~gantrylab.interop.fmu.units.base_exponents`).  The one log category,
``logStatusError``, carries the reason of each ``fmi2Error``; a character XML
cannot hold (a control character in a crane's description) becomes a space.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

from gantrylab import _version
from gantrylab.interop.fmu.spec import FmuModel
from gantrylab.interop.fmu.units import base_exponents

__all__ = ["model_description"]

_ATTRIBUTES = {
    "states": {"causality": "output", "variability": "continuous", "initial": "exact"},
    "derivatives": {"causality": "local", "variability": "continuous", "initial": "calculated"},
    "inputs": {"causality": "input", "variability": "continuous"},
    "parameters": {"causality": "parameter", "variability": "fixed", "initial": "exact"},
    "outputs": {"causality": "output", "variability": "continuous", "initial": "calculated"},
}


#: Characters XML 1.0 does not allow (the C0 controls but tab, line feed and carriage return).
_NOT_XML = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ufffe\uffff]")


def _number(value: float) -> str:
    return repr(float(value))


def _text(text: str) -> str:
    """``text`` with each character XML 1.0 cannot hold replaced by a space."""
    return _NOT_XML.sub(" ", text)


def model_description(
    fm: FmuModel,
    guid: str,
    sources: list[str],
    *,
    stop_time: float = 10.0,
    tolerance: float = 1e-10,
) -> bytes:
    """The model description of ``fm`` as UTF-8 XML.

    Parameters
    ----------
    fm : FmuModel
        The crane.
    guid : str
        The GUID the binary checks.
    sources : list of str
        The C files of ``sources/`` (listed under ``SourceFiles``).
    stop_time, tolerance : float
        The default experiment's end [s] and relative tolerance.
    """
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "2.0",
            "modelName": fm.identifier,
            "guid": guid,
            "description": _text(fm.title),
            "generationTool": f"gantrylab {_version.__version__}",
            "variableNamingConvention": "structured",
            "numberOfEventIndicators": "0",
        },
    )
    common = {"modelIdentifier": fm.identifier, "canNotUseMemoryManagementFunctions": "true"}
    for kind, extra in (
        ("ModelExchange", {"completedIntegratorStepNotNeeded": "true"}),
        ("CoSimulation", {"canHandleVariableCommunicationStepSize": "true"}),
    ):
        element = ET.SubElement(root, kind, {**common, **extra})
        files = ET.SubElement(element, "SourceFiles")
        for name in sources:
            ET.SubElement(files, "File", {"name": name})

    variables = fm.variables()
    units = ET.SubElement(root, "UnitDefinitions")
    for name in sorted({v.unit for _, _, v in variables}):
        unit = ET.SubElement(units, "Unit", {"name": name})
        ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in base_exponents(name).items()})

    categories = ET.SubElement(root, "LogCategories")
    ET.SubElement(categories, "Category", {"name": "logStatusError", "description": "the reason of an fmi2Error"})

    ET.SubElement(
        root,
        "DefaultExperiment",
        {"startTime": "0.0", "stopTime": _number(stop_time), "tolerance": _number(tolerance)},
    )

    mv = ET.SubElement(root, "ModelVariables")
    state_index = {v.name: vr + 1 for vr, kind, v in variables if kind == "states"}
    for vr, kind, v in variables:
        sv = ET.SubElement(
            mv, "ScalarVariable", {"name": v.name, "valueReference": str(vr), "description": _text(v.description)}
        )
        for k, value in _ATTRIBUTES[kind].items():
            sv.set(k, value)
        real = ET.SubElement(sv, "Real", {"unit": v.unit})
        if kind == "derivatives":
            real.set("derivative", str(state_index[v.name[len("der(") : -1]]))
        if v.start is not None and kind != "derivatives":
            real.set("start", _number(v.start))

    ms = ET.SubElement(root, "ModelStructure")
    outputs = ET.SubElement(ms, "Outputs")
    derivatives = ET.SubElement(ms, "Derivatives")
    initial = ET.SubElement(ms, "InitialUnknowns")
    depends = fm.dependencies()
    kinds = {vr: kind for vr, kind, _ in variables}

    def unknown(parent, vr: int, knowns: tuple[str, ...]) -> None:
        index = {"index": str(vr + 1)}
        if vr in depends:
            index["dependencies"] = " ".join(str(k + 1) for k in depends[vr] if kinds[k] in knowns)
        ET.SubElement(parent, "Unknown", index)

    for vr, kind, _ in variables:
        if kind in ("states", "outputs"):
            unknown(outputs, vr, ("states", "inputs"))
        if kind == "derivatives":
            unknown(derivatives, vr, ("states", "inputs"))
        if kind in ("derivatives", "outputs"):
            unknown(initial, vr, ("states", "inputs", "parameters"))

    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"
