"""The one plug-in registry: every registered plug-in walked by a meta-test, then the generic
``Registry`` on a small in-test family (errors, injected parameters, entry points, lazy imports)."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from usvdash.errors import ConfigError, UnknownNameError
from usvdash.registry import Param, PluginSpec, Registry

PACKAGE = Path(__file__).resolve().parents[2] / "usvdash"


def _registries() -> dict[str, Registry[Any]]:
    """Every ``Registry`` instance in a ``registry.py`` of the package, by kind."""
    found: dict[str, Registry[Any]] = {}
    for path in sorted(PACKAGE.rglob("registry.py")):
        if path.parent == PACKAGE:
            continue  # usvdash/registry.py defines the class, registers nothing
        module = importlib.import_module(".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts))
        for value in vars(module).values():
            if isinstance(value, Registry):
                found[value.kind] = value
    return found


REGISTRIES = _registries()
PLUGINS = [
    pytest.param(reg, name, id=f"{kind}-{name}")
    for kind, reg in REGISTRIES.items()
    for name, spec in reg.specs().items()
    if spec.origin == "built-in"
]
NOT_A_VALUE = object()
"""Of no parameter's type: every typed parameter must refuse it."""


def test_every_plug_point_is_on_the_one_registry() -> None:
    assert {"tracker", "controller", "source", "actuator"} <= set(REGISTRIES)
    assert REGISTRIES["tracker"].names()[:11] == [
        "mil", "kcf", "csrt", "nanotrack", "nanotrack-sea", "vittrack", "nanotrack3", "lightfc", "fusion",
        "oracle", "siamfc",
    ]
    assert REGISTRIES["controller"].names() == ["pid", "smc", "lqr"]
    assert sorted(REGISTRIES["source"].names()) == ["camera", "images", "mjpeg", "recording", "sim", "video"]
    assert sorted(REGISTRIES["actuator"].names()) == ["can", "mavlink", "sim"]


@pytest.mark.parametrize(("registry", "name"), PLUGINS)
def test_every_plugin_is_documented_and_typed(registry: Registry[Any], name: str) -> None:
    spec = registry.spec(name)
    assert len(spec.description) > 15, f"{registry.kind} '{name}' needs a one-line description"
    factory = getattr(importlib.import_module(spec.module), spec.factory)
    assert inspect.getdoc(factory), f"{spec.module}:{spec.factory} needs a docstring"
    params = registry.parameters(name)
    names = [p.name for p in params]
    assert set(spec.injected) <= set(names), "an injected parameter the factory does not take"
    cls = registry.params_type(name)
    if spec.params is None:
        assert cls is None
        kinds = {p.kind for p in inspect.signature(factory).parameters.values()}
        assert not kinds & {inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.VAR_POSITIONAL}
    else:
        assert cls is not None and dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen  # type: ignore[attr-defined]
        assert inspect.getdoc(cls), f"{spec.params} needs a docstring"
        # validate() skips importing a params module when no params are given: sound only if
        # every field the settings may set has a default.
        assert not [p.name for p in params if p.required and not p.injected]


@pytest.mark.parametrize(("registry", "name"), PLUGINS)
def test_every_plugin_rejects_unknown_params_by_name(registry: Registry[Any], name: str) -> None:
    start = f"{registry.kind} '{name}' has no parameter 'bogus_knob'; choose from: "
    with pytest.raises(ConfigError, match=start):
        registry.make(name, bogus_knob=1)  # refused before anything is built
    with pytest.raises(ConfigError, match=start):
        registry.validate(name, {"bogus_knob": 1})


@pytest.mark.parametrize(("registry", "name"), PLUGINS)
def test_every_typed_param_refuses_a_wrong_type(registry: Registry[Any], name: str) -> None:
    typed = [p for p in registry.parameters(name) if not p.injected and p.annotation is not Any]
    for p in typed:
        with pytest.raises(ConfigError, match=f"{registry.kind} '{name}' parameter '{p.name}': .*got <object"):
            registry.validate(name, {p.name: NOT_A_VALUE})


@pytest.mark.parametrize(("registry", "name"), PLUGINS)
def test_settings_neither_set_nor_need_injected_params(registry: Registry[Any], name: str) -> None:
    params = registry.parameters(name)
    for p in (p for p in params if p.injected):
        with pytest.raises(ConfigError, match=f"parameter '{p.name}' is set by the loop"):
            registry.validate(name, {p.name: None})
    required = [p.name for p in params if p.required and not p.injected]
    if required:
        with pytest.raises(ConfigError, match=f"{registry.kind} '{name}' needs parameter '{required[0]}'"):
            registry.validate(name, {})
    else:
        registry.validate(name, {})


@pytest.mark.parametrize("kind", ["tracker", "controller", "source", "actuator"])
def test_unknown_name_lists_every_choice(kind: str) -> None:
    registry = REGISTRIES[kind]
    choices = ", ".join(sorted(registry.names()))
    for call in (lambda: registry.make("bogus"), lambda: registry.validate("bogus", {}),
                 lambda: registry.spec("bogus"), lambda: registry.parameters("bogus")):
        with pytest.raises(UnknownNameError, match=f"^{kind} 'bogus' unknown; choose one of: {choices}$"):
            call()


def test_the_public_make_functions_keep_their_messages() -> None:
    from usvdash.control import make_controller
    from usvdash.control.actuators import make_actuator
    from usvdash.pipeline.sources import make_source
    from usvdash.pipeline.trackers import make_tracker

    with pytest.raises(UnknownNameError, match="tracker 'csrt2' unknown; choose one of: csrt, fusion, kcf, lightfc"):
        make_tracker("csrt2")
    with pytest.raises(ConfigError, match="tracker 'csrt' has no parameter 'padd'; choose from: use_hog,"):
        make_tracker("csrt", padd=2.0)
    with pytest.raises(ConfigError, match="controller 'pid' has no parameter 'kp'; choose from: kp_psi_n_rad,"):
        make_controller("pid", kp=1.0)
    with pytest.raises(ConfigError, match="actuator 'can' has no parameter 'chanel'; choose from: channel,"):
        make_actuator("can", chanel="vcan0")
    with pytest.raises(ConfigError, match="source 'sim' needs parameter 'world' \\(set by the loop\\)"):
        make_source("sim")


# ---------------------------------------------------------------- the generic Registry


@dataclass(frozen=True)
class Inner:
    """A nested group of parameters (filled from a mapping in the settings)."""

    gain: float = 1.0


@dataclass(frozen=True)
class DemoParams:
    """The parameters of the demo family."""

    rate_hz: float = 10.0
    label: str = "demo"
    enabled: bool = True
    inner: Inner = field(default_factory=Inner)

    def __post_init__(self) -> None:
        if not self.rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {self.rate_hz}")


@dataclass(frozen=True)
class Made:
    """What the demo factories return."""

    args: dict[str, Any]


def make_demo(**params: Any) -> Made:
    """The demo family, parameters in ``DemoParams``."""
    return Made(params)


def make_keyword(path: str, *, fps: float = 30.0, world: Any = None) -> Made:
    """A family whose keyword signature is the parameter list; ``world`` is injected."""
    return Made({"path": path, "fps": fps, "world": world})


def _demo() -> Registry[Made]:
    registry: Registry[Made] = Registry("widget")
    registry.register("demo", PluginSpec(__name__, "make_demo", "the demo family, a dataclass of params",
                                         # clock: a factory keyword
                                         params=f"{__name__}:DemoParams", injected=("clock",)))
    registry.register("keyword", PluginSpec(__name__, "make_keyword", "a family with a keyword signature",
                                            injected=("world",)))
    registry.register("ghost", PluginSpec("usvdash_no_such_module", "make", "a family that is not installed",
                                          params="usvdash_no_such_module:Params", needs=("usvdash_no_such_module",)))
    return registry


def test_register_names_describe_available() -> None:
    registry = _demo()
    assert registry.names() == ["demo", "keyword", "ghost"]
    with pytest.raises(ConfigError, match="widget 'demo' is already registered"):
        registry.register("demo", registry.spec("demo"))
    state = registry.available()
    assert state["demo"] is None and state["keyword"] is None
    assert "usvdash_no_such_module" in (state["ghost"] or "")
    row = {r["name"]: r for r in registry.describe()}["ghost"]
    assert (row["ready"], row["origin"], row["needs"]) == (False, "built-in", ["usvdash_no_such_module"])


def test_make_passes_params_and_injected_ones() -> None:
    registry = _demo()
    assert registry.make("demo", rate_hz=5.0, clock="c").args == {"rate_hz": 5.0, "clock": "c"}
    assert registry.make("keyword", path="a.mp4", world="w").args == {"path": "a.mp4", "fps": 30.0, "world": "w"}
    with pytest.raises(ConfigError, match="widget 'keyword' needs parameter 'path'$"):
        registry.make("keyword")
    with pytest.raises(ConfigError, match=r"widget 'ghost' \(built-in\) cannot be loaded: No module named"):
        registry.make("ghost")


def test_params_type_and_parameters() -> None:
    registry = _demo()
    assert registry.params_type("demo") is DemoParams and registry.params_type("keyword") is None
    assert registry.parameters("keyword") == (
        Param("path", str, required=True, injected=False),
        Param("fps", float, required=False, injected=False),
        Param("world", Any, required=False, injected=True),
    )
    assert [p.name for p in registry.parameters("demo")] == ["rate_hz", "label", "enabled", "inner", "clock"]


def test_validate_names_the_bad_parameter_and_the_valid_ones() -> None:
    registry = _demo()
    with pytest.raises(ConfigError, match="^widget 'demo' has no parameter 'rate'; choose from: rate_hz, label, "
                                          r"enabled, inner \(set by the loop: clock\)$"):
        registry.validate("demo", {"rate": 1.0})
    with pytest.raises(ConfigError, match="widget 'demo' has no parameters 'a', 'b'"):
        registry.validate("demo", {"a": 1, "b": 2})
    with pytest.raises(ConfigError, match="widget 'demo' parameter 'clock' is set by the loop"):
        registry.validate("demo", {"clock": 1})
    with pytest.raises(ConfigError, match="widget 'keyword' needs parameter 'path'$"):
        registry.validate("keyword", {"fps": 10})


@pytest.mark.parametrize(("params", "why"), [
    ({"rate_hz": "fast"}, "parameter 'rate_hz': Input should be a valid number.*got 'fast'"),
    ({"rate_hz": "10"}, "parameter 'rate_hz': Input should be a valid number, got '10'"),  # no silent str -> float
    ({"enabled": "yes"}, "parameter 'enabled': Input should be a valid boolean, got 'yes'"),
    ({"label": 3}, "parameter 'label': Input should be a valid string, got 3"),
    ({"inner": {"gain": "x"}}, "parameter 'inner': Input should be a valid number"),
    ({"rate_hz": -1.0}, "widget 'demo': rate_hz must be > 0, got -1.0"),  # the dataclass's own check
])
def test_validate_refuses_bad_types_and_values(params: dict[str, Any], why: str) -> None:
    with pytest.raises(ConfigError, match=why):
        _demo().validate("demo", params)


def test_validate_accepts_good_values_an_int_for_a_float_and_a_mapping_for_a_dataclass() -> None:
    registry = _demo()
    registry.validate("demo", {"rate_hz": 20, "label": "x", "enabled": False, "inner": {"gain": 2.0}})
    registry.validate("keyword", {"path": "clip.mp4", "fps": 25})


def test_validate_without_params_imports_no_params_module() -> None:
    _demo().validate("ghost", {})  # its module does not exist: nothing was imported
    with pytest.raises(ConfigError, match="widget 'ghost' .*params usvdash_no_such_module:Params cannot be loaded"):
        _demo().validate("ghost", {"x": 1})


def test_entry_point_plugins_join_the_table(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    site = tmp_path / "site"
    dist = site / "widget_extra-1.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: widget-extra\nVersion: 1.0\nSummary: extra widgets\n")
    (dist / "entry_points.txt").write_text(
        f"[usvdash.test_widgets]\nextra = {__name__}:make_demo\ndemo = elsewhere:make\nlost = widget_lost_pkg:make\n"
    )
    monkeypatch.syspath_prepend(str(site))
    registry = _demo()
    registry.group = "usvdash.test_widgets"
    assert registry.names() == ["demo", "keyword", "ghost", "extra", "lost"]  # built-in 'demo' wins
    assert registry.spec("extra").origin == "plug-in widget-extra"
    assert registry.spec("extra").description == "extra widgets (plug-in widget-extra)"
    assert registry.available()["extra"] is None
    assert "widget_lost_pkg not importable" in (registry.available()["lost"] or "")
    assert registry.make("extra", anything=1).args == {"anything": 1}  # **params: the plug-in checks them
    registry.validate("lost", {"x": 1})  # by name only at load: a plug-in's module may be heavy
    with pytest.raises(ConfigError, match=r"widget 'lost' \(plug-in widget-extra\) cannot be loaded"):
        registry.make("lost")


def test_listing_imports_no_family() -> None:
    code = (
        "import sys\n"
        "from usvdash.pipeline.trackers import available\n"
        "from usvdash.control.actuators.registry import ACTUATORS\n"
        "available(); ACTUATORS.available(); ACTUATORS.describe()\n"
        "heavy = [m for m in ('cv2', 'can', 'pymavlink', 'usvdash.pipeline.trackers.nanotrack',"
        " 'usvdash.control.actuators.can') if m in sys.modules]\n"
        "assert not heavy, heavy\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=PACKAGE.parent)
