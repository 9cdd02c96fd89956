"""One plug-in registry for every plug point: trackers, controllers, frame sources, actuators, nav.

A ``Registry[T]`` maps a name to a ``PluginSpec`` (where the factory lives, what parameters it
takes, what it needs). Nothing is imported until a plug-in is made or its parameters are checked,
so listing plug-ins (``names``, ``describe``, ``available``) stays cheap. Plug-ins published
through an entry-point group (``usvdash.trackers``) join the same table; built-in names win.

Parameters come from one of two places:

- ``params="module:ClassName"``: a frozen dataclass whose fields are the parameter list;
- ``params=None``: the factory's keyword signature is the parameter list.

``injected`` names the parameters the loop supplies at build time (the simulator's ``world``, a
lock, the camera rate): ``make`` accepts them, but the settings may neither set nor need them.

Both ``make`` and ``validate`` reject an unknown parameter by name, listing the valid ones, so
a misspelt key is an error instead of a TypeError from deep inside a constructor or, worse, a
silently ignored setting.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import inspect
import typing
from collections.abc import Callable, Mapping
from dataclasses import KW_ONLY, dataclass, field
from typing import Any, Generic, TypeVar, cast

from usvdash.errors import ConfigError, UnknownNameError

T = TypeVar("T")

BUILT_IN = "built-in"


@dataclass(frozen=True)
class PluginSpec:
    """Where one plug-in lives and what it takes; nothing is imported until it is used."""

    module: str
    """Dotted module holding the factory, imported on first use."""
    factory: str
    """Attribute of ``module`` called with the parameters (a class or a function)."""
    description: str
    """One line for the dashboard and ``--help``: what it is and when to pick it."""
    _: KW_ONLY
    params: str | None = None
    """``module:ClassName`` of the frozen params dataclass, or None: the factory's keywords."""
    needs: tuple[str, ...] = ()
    """What it needs beyond the core install: model files (trackers) or importable modules."""
    injected: tuple[str, ...] = ()
    """Parameters the loop passes at build time; never asked of the settings."""
    origin: str = BUILT_IN
    """``built-in``, or ``plug-in <distribution>`` for an entry point."""
    load: Callable[[], Callable[..., Any]] | None = field(default=None, compare=False, repr=False)
    """Loader of the factory (an entry point's ``load``); None: import ``module``."""


@dataclass(frozen=True)
class Param:
    """One parameter of a plug-in, as the registry checks it."""

    name: str
    annotation: Any
    """The resolved type hint, or ``Any`` when there is none (nothing to check)."""
    required: bool
    injected: bool


@dataclass(frozen=True)
class _Shape:
    params: tuple[Param, ...]
    open: bool
    """The factory takes ``**kwargs`` and no params dataclass lists them: any keyword passes."""


NeedsCheck = Callable[[PluginSpec], "str | None"]
ParamsCheck = Callable[[str, type, dict[str, Any]], object]


class Registry(Generic[T]):
    """Name -> ``PluginSpec`` for one kind of plug-in (``kind`` names it in every message).

    Args:
        kind: the word used in messages: "tracker", "controller", "source", "actuator", ...
        group: entry-point group whose plug-ins join the table (built-in names win).
        check_needs: why a built-in's ``needs`` are not met (or None); default: each need is a
            module that must be importable.
        check_params: builds the params dataclass from settings values, raising ConfigError on a
            bad value (``validate``); default: ``cls(**params)`` with its ``__post_init__``.
    """

    def __init__(
        self,
        kind: str,
        *,
        group: str | None = None,
        check_needs: NeedsCheck | None = None,
        check_params: ParamsCheck | None = None,
    ) -> None:
        self.kind = kind
        self.group = group
        self._check_needs = check_needs or _modules_reason
        self._check_params = check_params or _construct
        self._builtin: dict[str, PluginSpec] = {}
        self._shapes: dict[tuple[str, PluginSpec], _Shape] = {}

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}, {list(self._builtin)})"

    # ------------------------------------------------------------------ the table
    def register(self, name: str, spec: PluginSpec) -> None:
        """Add a built-in plug-in; a second spec under the same name is refused."""
        if name in self._builtin:
            raise ConfigError(f"{self.kind} '{name}' is already registered ({self._builtin[name].module})")
        self._builtin[name] = spec

    def specs(self) -> dict[str, PluginSpec]:
        """Built-in specs, then entry-point plug-ins (looked up on every call: installs change)."""
        table = dict(self._builtin)
        if self.group:
            for name, spec in entry_point_specs(self.group).items():
                table.setdefault(name, spec)
        return table

    def spec(self, name: str) -> PluginSpec:
        """The spec of ``name``; UnknownNameError lists the choices."""
        table = self.specs()
        if name not in table:
            raise UnknownNameError(self.kind, name, table)
        return table[name]

    def names(self) -> list[str]:
        """Registered names, built-ins first in registration order."""
        return list(self.specs())

    def describe(self) -> list[dict[str, Any]]:
        """One row per plug-in for a UI: name, description, needs, ready, reason, origin."""
        ready = self.available()
        return [
            {
                "name": name,
                "description": spec.description,
                "needs": list(spec.needs),
                "ready": ready[name] is None,
                "reason": ready[name],
                "origin": spec.origin,
            }
            for name, spec in self.specs().items()
        ]

    def available(self) -> dict[str, str | None]:
        """``{name: None}`` when ready to make, else ``{name: why not}``; imports no plug-in."""
        out: dict[str, str | None] = {}
        for name, spec in self.specs().items():
            if spec.origin != BUILT_IN:
                out[name] = _plugin_reason(spec)
            else:
                out[name] = self._check_needs(spec)
        return out

    # ------------------------------------------------------------------ parameters
    def params_type(self, name: str) -> type | None:
        """The frozen params dataclass of ``name`` (imports its module), or None: keywords."""
        spec = self.spec(name)
        return self._params_class(name, spec) if spec.params else None

    def parameters(self, name: str) -> tuple[Param, ...]:
        """Every parameter ``name`` accepts, injected ones included (imports its module)."""
        spec = self.spec(name)
        return self._shape(name, spec).params

    def validate(self, name: str, params: Mapping[str, Any]) -> None:
        """Check a name and its parameters as the settings give them, without making anything.

        Injected parameters are neither required nor allowed. A params dataclass's module is
        imported only when ``params`` is not empty (its fields all have defaults); a keyword
        factory's module is imported to see which keywords it requires. Entry-point plug-ins are
        checked by name only: their modules may be heavy, and they check their own parameters.

        Raises:
            UnknownNameError: ``name`` is not registered (the message lists the choices).
            ConfigError: a parameter is unknown, injected, missing, of the wrong type or value.
        """
        spec = self.spec(name)
        if spec.origin != BUILT_IN or (not params and spec.params is not None):
            return
        shape = self._shape(name, spec)
        given = dict(params)
        self._check_unknown(name, shape, given, settings=True)
        by_name = {p.name: p for p in shape.params}
        _check_types(self.kind, name, {k: (by_name[k].annotation, v) for k, v in given.items() if k in by_name})
        self._check_missing(name, shape, given, settings=True)
        if spec.params is not None:
            cls = self._params_class(name, spec)
            if any(p.injected and p.name in _field_names(cls) for p in shape.params):
                return  # the dataclass cannot be built without what the loop injects
            try:
                self._check_params(name, cls, given)
            except ConfigError:
                raise
            except (TypeError, ValueError) as exc:
                raise ConfigError(f"{self.kind} '{name}': {exc}") from None

    def factory(self, name: str) -> Callable[..., T]:
        """The callable behind ``name`` (imports its module; ConfigError when it cannot)."""
        return self._factory(name, self.spec(name))

    def make(self, name: str, **params: Any) -> T:
        """``factory(**params)`` of the plug-in ``name``.

        Raises:
            UnknownNameError: ``name`` is not registered (the message lists the choices).
            ConfigError: a parameter is unknown, or a required one is missing; the plug-in's
                module cannot be imported; or whatever the factory raises for a bad value.
        """
        spec = self.spec(name)
        factory = self._factory(name, spec)
        shape = self._shape(name, spec, factory)
        self._check_unknown(name, shape, params, settings=False)
        self._check_missing(name, shape, params, settings=False)
        return cast(T, factory(**params))

    # ------------------------------------------------------------------ internals
    def _factory(self, name: str, spec: PluginSpec) -> Callable[..., Any]:
        try:
            if spec.load is not None:
                return spec.load()
            module = importlib.import_module(spec.module)
        except ImportError as exc:
            raise ConfigError(f"{self.kind} '{name}' ({spec.origin}) cannot be loaded: {exc}") from exc
        try:
            return cast(Callable[..., Any], getattr(module, spec.factory))
        except AttributeError:
            raise ConfigError(
                f"{self.kind} '{name}' ({spec.origin}): module {spec.module} has no {spec.factory}"
            ) from None

    def _params_class(self, name: str, spec: PluginSpec) -> type:
        assert spec.params is not None
        try:
            cls = _import_attr(spec.params)
        except (ImportError, AttributeError) as exc:
            raise ConfigError(
                f"{self.kind} '{name}' ({spec.origin}): params {spec.params} cannot be loaded: {exc}"
            ) from exc
        if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
            raise ConfigError(f"{self.kind} '{name}': params {spec.params} is not a dataclass")
        return cls

    def _shape(self, name: str, spec: PluginSpec, factory: Callable[..., Any] | None = None) -> _Shape:
        key = (name, spec)
        if key in self._shapes:
            return self._shapes[key]
        if spec.params:
            shape = _dataclass_shape(spec, self._params_class(name, spec))
        else:
            shape = _signature_shape(spec, factory or self._factory(name, spec))
        if spec.origin == BUILT_IN:  # a plug-in's module may change between calls (installs)
            self._shapes[key] = shape
        return shape

    def _check_unknown(self, name: str, shape: _Shape, params: Mapping[str, Any], *, settings: bool) -> None:
        """Every key is a parameter (and, from the settings, not one the loop injects)."""
        settable = [p.name for p in shape.params if not (settings and p.injected)]
        injected = [p.name for p in shape.params if p.injected]
        if settings:
            bad = [k for k in params if k in injected]
            if bad:
                raise ConfigError(
                    f"{self.kind} '{name}' parameter '{bad[0]}' is set by the loop at build time, "
                    f"not in the settings; remove it"
                )
        unknown = [k for k in params if k not in settable]
        if unknown and not shape.open:
            word = "parameter" if len(unknown) == 1 else "parameters"
            extra = f" (set by the loop: {', '.join(injected)})" if settings and injected else ""
            raise ConfigError(
                f"{self.kind} '{name}' has no {word} {', '.join(map(repr, unknown))}; "
                f"choose from: {', '.join(settable) or '(none)'}{extra}"
            )

    def _check_missing(self, name: str, shape: _Shape, params: Mapping[str, Any], *, settings: bool) -> None:
        """Every required parameter is given (from the settings: every one not injected)."""
        injected = [p.name for p in shape.params if p.injected]
        missing = [p.name for p in shape.params
                   if p.required and p.name not in params and not (settings and p.injected)]
        if missing:
            how = " (set by the loop)" if all(n in injected for n in missing) else ""
            raise ConfigError(f"{self.kind} '{name}' needs parameter {', '.join(map(repr, missing))}{how}")


def entry_point_specs(group: str) -> dict[str, PluginSpec]:
    """Specs of the installed plug-ins in ``group``, by entry-point name (first one wins).

    The description is the distribution's summary (its metadata), so listing imports nothing.
    """
    from importlib.metadata import entry_points

    found: dict[str, PluginSpec] = {}
    for ep in entry_points(group=group):
        if ep.name in found:
            continue
        dist = getattr(ep, "dist", None)
        origin = f"plug-in {dist.name if dist else '?'}"
        summary = (dist.metadata.get("Summary") if dist else None) or ep.value  # Summary is optional
        found[ep.name] = PluginSpec(
            ep.module, ep.attr or "", f"{summary} ({origin})", origin=origin, load=ep.load,
        )
    return found


def _plugin_reason(spec: PluginSpec) -> str | None:
    """None when a plug-in's module can be found, else why not (without importing it)."""
    if _findable(spec.module):
        return None
    top = spec.module.split(".")[0]
    return f"{spec.origin}: module {spec.module} not importable (is {top} installed?)"


def _modules_reason(spec: PluginSpec) -> str | None:
    """The default ``check_needs``: every need is a module that must be importable."""
    for module in spec.needs:
        if not _findable(module):
            return f"needs the Python module '{module}', which is not installed"
    return None


def _findable(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def _import_attr(address: str) -> Any:
    """``module:attr`` -> the attribute (imports the module)."""
    module, _, attr = address.partition(":")
    return getattr(importlib.import_module(module), attr)


def _field_names(cls: type) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)}


def _dataclass_shape(spec: PluginSpec, cls: type) -> _Shape:
    hints = _hints(cls)
    params = [
        Param(
            f.name,
            hints.get(f.name, Any),
            required=f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING,
            injected=f.name in spec.injected,
        )
        for f in dataclasses.fields(cls)
        if f.init
    ]
    names = {p.name for p in params}
    params += [Param(n, Any, required=False, injected=True) for n in spec.injected if n not in names]
    return _Shape(tuple(params), open=False)


def _signature_shape(spec: PluginSpec, factory: Callable[..., Any]) -> _Shape:
    signature = inspect.signature(factory)
    target = factory.__init__ if inspect.isclass(factory) else factory
    hints = _hints(target)
    params: list[Param] = []
    is_open = False
    for p in signature.parameters.values():
        if p.kind is p.VAR_KEYWORD:
            is_open = True
        elif p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY):
            params.append(Param(p.name, hints.get(p.name, Any), required=p.default is p.empty,
                                injected=p.name in spec.injected))
    return _Shape(tuple(params), open=is_open)


def _hints(obj: Any) -> dict[str, Any]:
    """Resolved type hints; a hint that cannot be resolved (a TYPE_CHECKING name) becomes Any."""
    module = inspect.getmodule(obj)
    namespace = dict(vars(module)) if module else {}
    try:
        return typing.get_type_hints(obj, globalns=namespace)
    except (NameError, TypeError, AttributeError):
        raw = dict(getattr(obj, "__annotations__", {}))
    out: dict[str, Any] = {}
    for key, hint in raw.items():  # one at a time, so one unresolvable hint spoils only itself
        holder = type("_Hint", (), {"__annotations__": {key: hint}})
        try:
            out[key] = typing.get_type_hints(holder, globalns=namespace)[key]
        except (NameError, TypeError, AttributeError):
            out[key] = Any
    return out


def _check_types(kind: str, name: str, values: Mapping[str, tuple[Any, Any]]) -> None:
    """Each value against its hint: numbers and flags strictly, mappings may fill a dataclass."""
    from pydantic import ConfigDict, ValidationError, create_model

    keys = [k for k, (hint, _) in values.items() if hint is not Any]
    if not keys:
        return
    # Fields named f0, f1, ...: a parameter may be called like a BaseModel attribute ("copy").
    fields: dict[str, Any] = {f"f{i}": (values[k][0], ...) for i, k in enumerate(keys)}
    given = {f"f{i}": values[k][1] for i, k in enumerate(keys)}
    strict = create_model(
        "StrictParams", __config__=ConfigDict(arbitrary_types_allowed=True, strict=True), **fields
    )
    lax = create_model("LaxParams", __config__=ConfigDict(arbitrary_types_allowed=True), **fields)
    try:
        strict.model_validate(given)
        return
    except ValidationError as exc:
        errors = exc.errors()
    lax_errors: dict[str, str] = {}
    try:
        lax.model_validate(given)
    except ValidationError as exc:
        lax_errors = {str(e["loc"][0]): e["msg"] for e in exc.errors()}
    for err in errors:
        field_name = str(err["loc"][0])
        value = given[field_name]
        if isinstance(value, (dict, list)) and field_name not in lax_errors:
            continue  # a mapping that fills a nested params dataclass, e.g. loss: {min_score: 0.5}
        key = keys[int(field_name[1:])]
        raise ConfigError(
            f"{kind} '{name}' parameter '{key}': {lax_errors.get(field_name, err['msg'])}, got {value!r}"
        )


def _construct(name: str, cls: type, params: dict[str, Any]) -> object:
    """The default value check: build the params dataclass (its ``__post_init__`` runs)."""
    return cls(**params)
