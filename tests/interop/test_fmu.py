"""FMU export: FMPy validates the FMUs and simulates them (model exchange and co-simulation) as gantrylab does.

The paper's crane (forced: friction and the force on the cart) and the 3-D
crane ``inteco-3dcrane`` are exported once per module; each run gets the same
piecewise-constant inputs and initial state as the reference
(:func:`gantrylab.sim.simulate` and :func:`gantrylab.sim.member.simulate_member`
at their default tolerances) and must agree with it to 1e-8 in every state.
The paper's crane runs at parameters other than its preset's, given as start
values, so the FMU reads its parameters at run time.
"""

from __future__ import annotations

import dataclasses
import struct
import zipfile
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy", reason="the fmu extra is not installed (pip install -e '.[fmu]')")

from fmpy import extract, read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Model, FMU2Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from gantrylab.app.cli import main  # noqa: E402
from gantrylab.errors import OutputError  # noqa: E402
from gantrylab.interop.fmu import build, export_fmu, fmu_model  # noqa: E402
from gantrylab.model.family.numeric import member_model  # noqa: E402
from gantrylab.model.family.presets import member_preset  # noqa: E402
from gantrylab.model.numeric import crane_model  # noqa: E402
from gantrylab.params import CraneParams  # noqa: E402
from gantrylab.sim.member import Profile, simulate_member  # noqa: E402
from gantrylab.sim.simulate import simulate  # noqa: E402

TOLERANCE = 1e-8
DT = 0.01
KINDS = ("ModelExchange", "CoSimulation")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fmu")
    paper = export_fmu(fmu_model(CraneParams.preset("paper")), folder / "paper.fmu")
    crane3d = export_fmu(fmu_model(member_preset("inteco-3dcrane")), folder / "inteco.fmu")
    return {"paper": paper, "inteco-3dcrane": crane3d}


def _signal(profiles: dict[str, Profile], names, t_end: float) -> np.ndarray:
    """The profiles as FMPy's input table: a repeated time for each jump (the value before, then after)."""
    rows = []
    for t in sorted({0.0, t_end, *(t for p in profiles.values() for t in p.times)}):
        before = [profiles[n].at(np.nextafter(t, -np.inf)) if t > 0 else profiles[n].at(t) for n in names]
        after = [profiles[n].at(t) for n in names]
        if before != after:
            rows.append((t, *before))
        rows.append((t, *after))
    return np.array(rows, dtype=[("time", float)] + [(n, float) for n in names])


def _fmu_run(path: Path, kind: str, t_end: float, start: dict, signal, names) -> np.ndarray:
    res = simulate_fmu(
        str(path),
        fmi_type=kind,
        stop_time=t_end,
        output_interval=DT,
        relative_tolerance=1e-12,
        input=signal,
        start_values=start,
        output=list(names),
    )
    return res


def _at(res, times: np.ndarray):
    """The rows of an FMPy result at ``times`` (after an event, where a time is recorded twice)."""
    idx = np.searchsorted(res["time"], times + 1e-9, side="right") - 1
    assert np.allclose(res["time"][idx], times, rtol=0, atol=1e-9)
    return res[idx]


@pytest.mark.parametrize("crane", ["paper", "inteco-3dcrane"])
def test_fmpy_validates_the_fmu(fmus, crane):
    assert validate_fmu(str(fmus[crane].path)) == []


@pytest.mark.parametrize("kind", KINDS)
def test_paper_crane_fmu_matches_simulate(fmus, kind):
    params = dataclasses.replace(CraneParams.preset("paper"), l=0.3, b2=0.8)
    model = crane_model(params, "forced")
    z0 = model.state(theta=0.3, x=0.1, x_dot=-0.2)
    t_end = 3.0
    force = Profile((0.0, 1.0), (0.5, -0.3))
    ref = simulate(model, (0.0, t_end), z0, controller=lambda t, z: force.at(t), breakpoints=[1.0], dt=DT)
    start = {**dict(zip(model.state_names, z0)), "l": params.l, "b2": params.b2}
    res = _fmu_run(fmus["paper"].path, kind, t_end, start, _signal({"F": force}, ["F"], t_end), model.state_names)
    res = _at(res, ref.t)
    err = max(np.max(np.abs(res[n] - ref[n])) for n in model.state_names)
    assert err < TOLERANCE
    assert np.ptp(ref["theta"]) > 0.3  # a run that moves: the agreement is not that of two rests


@pytest.mark.parametrize("kind", KINDS)
def test_3d_crane_fmu_matches_simulate_member(fmus, kind):
    desc = member_preset("inteco-3dcrane")
    model = member_model(desc)
    z0 = model.state(alpha=0.1, beta=-0.05, y_dot=0.05)
    t_end = 2.0
    weight = desc.values["m_p"] * desc.values["g"]
    profiles = {
        "F_x": Profile((0.0, 1.0), (2.0, 0.0)),
        "F_y": Profile.constant(-1.0),
        "F_h": Profile((0.0, 0.5), (1.07 * weight, 0.92 * weight)),
    }
    ref = simulate_member(model, t_end, z0, profiles, dt=DT)
    names = [*model.state_names, "energy"]
    start = dict(zip(model.state_names, z0))
    signal = _signal(profiles, model.input_names, t_end)
    res = _at(_fmu_run(fmus["inteco-3dcrane"].path, kind, t_end, start, signal, names), ref.t)
    err = max(np.max(np.abs(res[n] - ref[n])) for n in model.state_names)
    assert err < TOLERANCE
    scale = desc.energy_scale()
    assert np.max(np.abs(res["energy"] - ref["energy"])) < TOLERANCE * scale
    assert np.ptp(ref["l"]) > 0.01 and np.ptp(ref["beta"]) > 0.05  # the hoist and both sways move


def _instance(path: Path, cls):
    """An instance of the FMU at ``path`` (``FMU2Model`` or ``FMU2Slave``) and its value references by name."""
    md = read_model_description(str(path))
    fmu = cls(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier=md.coSimulation.modelIdentifier)
    fmu.instantiate()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def _initialized(fmu, start: dict | None = None, vr=None) -> None:
    fmu.reset()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    for name, value in (start or {}).items():
        fmu.setReal([vr[name]], [value])
    fmu.exitInitializationMode()


def test_model_structure_names_what_each_unknown_depends_on(fmus):
    """States as outputs depend on themselves only (no feedthrough); der(q) on q_dot; der(q_dot) on the inputs."""
    md = read_model_description(str(fmus["inteco-3dcrane"].path))
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    deps = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    assert {n: d for n, d in deps.items() if n != "energy"} == {n: {n} for n in deps if n != "energy"}
    assert deps["energy"] & inputs == set() and "x" not in deps["energy"] and "x_dot" in deps["energy"]
    der = {u.variable.name: {d.name for d in u.dependencies} for u in md.derivatives}
    assert der["der(l)"] == {"l_dot"} and der["der(beta)"] == {"beta_dot"}
    assert all(inputs <= der[f"der({n}_dot)"] for n in ("x", "y", "l", "alpha", "beta"))
    init = {u.variable.name: {d.name for d in u.dependencies} for u in md.initialUnknowns}
    assert {"m_p", "F_h", "l"} <= init["der(l_dot)"]


def test_derivatives_do_not_depend_on_what_the_structure_leaves_out(fmus):
    """The paper crane's der(x_dot) leaves out x: moving the cart changes no derivative; a swing does."""
    fmu, vr = _instance(fmus["paper"].path, FMU2Model)
    md = read_model_description(str(fmus["paper"].path))
    der = {u.variable.name: {d.name for d in u.dependencies} for u in md.derivatives}
    assert "x" not in der["der(x_dot)"] | der["der(theta_dot)"] and "theta" in der["der(x_dot)"]
    values = []
    for start in ({"theta": 0.2, "F": 1.0}, {"theta": 0.2, "F": 1.0, "x": 0.7}, {"theta": 0.3, "F": 1.0}):
        _initialized(fmu, start, vr)
        values.append(fmu.getReal([vr["der(x_dot)"], vr["der(theta_dot)"]]))
    fmu.terminate()
    fmu.freeInstance()
    assert values[0] == values[1] and values[0] != values[2]


def test_fmu_refuses_misuse_with_an_error_and_a_message(fmus, capsys):
    """An unknown value reference, a parameter set after the initialization, an infinite step, NULL arrays and a
    singular mass matrix (a rope of length 0) each give fmi2Error and a logged reason; after a reset it runs."""
    fmu, vr = _instance(fmus["inteco-3dcrane"].path, FMU2Slave)
    cases = [
        (lambda: fmu.getReal([10_000]), "unknown value reference"),
        (lambda: fmu.setReal([vr["m_p"]], [2.0]), "m_p cannot be set now"),
        (lambda: fmu.doStep(0.0, float("inf")), "the step size must be >= 0 and finite"),
        (lambda: fmu.fmi2GetReal(fmu.component, None, 1, None), "fmi2GetReal: a NULL array"),
    ]
    for call, reason in cases:
        _initialized(fmu)
        with pytest.raises(FMICallException, match="status 3"):
            call()
        assert reason in capsys.readouterr().out
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode failed with status 3"):
        _initialized(fmu, {"l": 0.0}, vr)
    assert "the mass matrix is singular" in capsys.readouterr().out
    _initialized(fmu, {"F_h": 10.0}, vr)
    fmu.doStep(0.0, 0.01)
    assert fmu.getReal([vr["l"]])[0] < 0.5  # the pull lifts the load: the instance runs after the errors
    fmu.terminate()
    fmu.freeInstance()


def test_co_simulation_step_is_fourth_order(tmp_path):
    """Halving the internal step of fmi2DoStep divides the error by 2^4 (its RK4), within +-0.2 in the order."""
    params = CraneParams.preset("paper")
    model = crane_model(params, "forced")
    z0 = model.state(theta=0.3)
    ref = simulate(model, (0.0, 2.0), z0, controller=lambda t, z: 0.5, dt=0.1, rtol=1e-13, atol=1e-15)
    signal = _signal({"F": Profile.constant(0.5)}, ["F"], 2.0)
    errors = []
    for h in (0.005, 0.0025):
        path = export_fmu(fmu_model(params), tmp_path / f"h{h}.fmu", cs_step=h).path
        res = simulate_fmu(
            str(path),
            fmi_type="CoSimulation",
            stop_time=2.0,
            output_interval=0.1,
            input=signal,
            start_values=dict(zip(model.state_names, z0)),
            output=list(model.state_names),
        )
        errors.append(max(np.max(np.abs(res[n] - ref[n])) for n in model.state_names))
    assert abs(np.log2(errors[0] / errors[1]) - 4.0) < 0.2, errors


def _needed(library: bytes) -> list[str]:
    """The DT_NEEDED entries of a 64-bit little-endian ELF shared library (its dynamic dependencies)."""
    assert library[:4] == b"\x7fELF" and library[4] == 2 and library[5] == 1
    (shoff,) = struct.unpack_from("<Q", library, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", library, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", library, shoff + i * shentsize) for i in range(shnum)]
    names = []
    for _, sh_type, _, _, offset, size, link, _, _, entsize in sections:
        if sh_type != 6:  # SHT_DYNAMIC
            continue
        strtab = sections[link][4]
        for k in range(0, size, entsize):
            tag, value = struct.unpack_from("<qQ", library, offset + k)
            if tag == 1:  # DT_NEEDED
                end = library.index(b"\0", strtab + value)
                names.append(library[strtab + value : end].decode())
    return names


@pytest.mark.parametrize("crane", ["paper", "inteco-3dcrane"])
def test_fmu_contains_no_python(fmus, crane):
    b = fmus[crane]
    with zipfile.ZipFile(b.path) as zf:
        members = zf.namelist()
        library = zf.read(f"binaries/linux64/{b.identifier}.so")
        sources = [zf.read(m) for m in members if m.startswith("sources/")]
    assert not [m for m in members if m.endswith((".py", ".pyc", ".pyd")) or "python" in m.lower()]
    assert set(members) == {
        "modelDescription.xml",
        f"binaries/linux64/{b.identifier}.so",
        "sources/gantrylab_model.h",
        "sources/gantrylab_model.c",
        "sources/gantrylab_fmi2.c",
    }
    needed = _needed(library)
    assert "libc.so.6" in needed  # the parse finds the dependencies there are
    assert not [n for n in needed if "python" in n.lower()], needed
    assert b"Py_" not in library and not any(b"Python.h" in s for s in sources)


def test_generated_code_reads_the_parameters(fmus):
    """The parameters enter the C code as variables, not as the preset's numbers."""
    with zipfile.ZipFile(fmus["paper"].path) as zf:
        code = zf.read("sources/gantrylab_model.c").decode()
    body = code[code.index("void gl_mass_forcing") :]
    fm = fmu_model(CraneParams.preset("paper"))
    assert [f"const double p_{v.name} = p[{i}];" in body for i, v in enumerate(fm.parameters)] == [True] * 8
    assert [v.name for v in fm.parameters if repr(v.start) in body] == []


def test_no_compiler_is_one_line(monkeypatch, tmp_path):
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(OutputError, match=r"^cannot build the FMU: no C compiler found \(looked for \$CC, cc, gcc"):
        build.find_compiler()


def test_compiler_that_hangs_is_one_line(monkeypatch, tmp_path):
    import subprocess

    def hang(cmd, **kw):
        raise subprocess.TimeoutExpired(cmd, kw["timeout"])

    monkeypatch.setattr(subprocess, "run", hang)
    with pytest.raises(OutputError, match=r"^cannot build the FMU: cc did not finish within 600 s$"):
        build._compile(["cc"], tmp_path, tmp_path, tmp_path / "x.so")


def test_compiler_that_fails_silently_is_one_line(tmp_path):
    with pytest.raises(OutputError, match=r"^cannot build the FMU: false failed \(exit 1\): it printed nothing on"):
        build._compile(["false"], tmp_path, tmp_path, tmp_path / "x.so")


def test_cli_writes_the_fmu_and_refuses_a_bad_preset(capsys, tmp_path):
    assert main(["fmu", "--preset", "nope", "--out", str(tmp_path)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1
    assert err.startswith("gantrylab: error: unknown preset 'nope'; known: paper, light")
    assert main(["fmu", "--preset", "light", "--config", "free", "--out", str(tmp_path)]) == 0
    out, _ = capsys.readouterr()
    path = tmp_path / "gantrylab_light_free.fmu"
    assert f"Wrote: {path}" in out and validate_fmu(str(path)) == []
    assert main(["fmu", "--preset", "ip02-pendulum", "--config", "full", "--out", str(tmp_path)]) == 2
    assert "--config applies to the paper's crane" in capsys.readouterr().err
    assert main(["fmu", "--set", "K=5", "--out", str(tmp_path / "k")]) == 2  # forced: no spring
    err = capsys.readouterr().err
    assert err.startswith("gantrylab: error: --set K=5 does not apply: K does not enter the 'forced' configuration")
    assert not (tmp_path / "k").exists()


def test_model_description_is_xml_whatever_the_description_says():
    """A control character in a crane's description (from its TOML file) is replaced, not written into the XML."""
    from xml.etree import ElementTree

    from gantrylab.interop.fmu.xml import model_description

    fm = dataclasses.replace(fmu_model(CraneParams.preset("paper")), title='a\x07b <&> "c"\nd')
    root = ElementTree.fromstring(model_description(fm, "{0}", []))
    assert root.get("description") == 'a b <&> "c"\nd'
    assert [c.get("name") for c in root.find("LogCategories")] == ["logStatusError"]
