"""Load a :class:`~tendonarm.model.params.SystemParams` from a preset name or a TOML file.

A TOML scenario either starts from a preset and changes some fields::

    preset = "arm1x2"
    duration = 15.0

    [environment]
    Ke = 3.449
    De = 3.612
    changes = [[7.5, 10.0, 1.0]]   # from 7.5 s on: Ke = 10, De = 1

    [controller]
    env_compensation = "fixed"
    Ke_hat = 3.7819

or describes a whole arm, with every section (``arm``, ``motor``,
``plant_spring``, ``hysteresis``, ``controller`` with ``controller.spring``,
and a top-level ``Jj``). Unknown keys and wrong types are refused with the
key's full dotted name; invalid values are refused with the message of the
parameter class, its field renamed to the dotted key (``arm.mass``, not
``ArmParams.mass``). :func:`load_system` then runs the design-time stability
checks of :mod:`tendonarm.control.checks`, so that gains which make a loop
unstable are refused before a run starts.
"""

from __future__ import annotations

import dataclasses
import difflib
import tomllib
import types
import typing
from pathlib import Path
from typing import Any

from tendonarm import presets
from tendonarm.errors import ParameterError
from tendonarm.model.params import SpringParams, SystemParams, apply_changes

__all__ = ["load_system", "system_from_dict"]


def load_system(source: str | Path, *, check: bool = True) -> SystemParams:
    """A preset name or the path of a TOML scenario file, as a ``SystemParams``.

    Parameters
    ----------
    source : str or Path
        A registered preset (``tendonarm presets``) or a TOML file (UTF-8,
        with or without a byte-order mark).
    check : bool
        Run :func:`tendonarm.control.checks.check_scenario`: refuse gains that
        make the motor or joint loop unstable at the control period.

    Returns
    -------
    SystemParams
        Validated.

    Raises
    ------
    ParameterError
        The name is neither a preset nor a readable TOML file, or the file's
        content is invalid, or a loop is unstable (one line naming the key and
        the fix).

    See Also
    --------
    tendonarm.make : The same from Python.
    tendonarm.SystemParams : What the file describes.
    """
    text = str(source)
    known = {spec.name for spec in presets.list_presets()}
    if text in known:
        params = presets.make(text)
        if check:
            _check(params, "")
        return params
    path = Path(text)
    if not path.exists():
        raise ParameterError(
            f"{text!r} is neither a preset ({', '.join(sorted(known))}) nor an existing TOML file"
        )
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ParameterError(
            f"{path}: cannot be read ({exc.strerror or exc}); give a TOML file"
        ) from None
    try:
        # utf-8-sig: a byte-order mark (Windows editors) is not an error
        data = tomllib.loads(raw.decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        raise ParameterError(
            f"{path}: not UTF-8 text (byte {exc.start} is 0x{raw[exc.start]:02x}); "
            "give a TOML scenario file saved as UTF-8"
        ) from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(
            f"{path}: not valid TOML ({exc}); fix the syntax at that line"
        ) from None
    if not data:
        raise ParameterError(
            f'{path}: the file has no settings; start it with preset = "arm1x2" '
            "(see tendonarm presets) or describe a whole arm"
        )
    try:
        params = system_from_dict(data)
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from None
    if check:
        _check(params, f"{path}: ")
    return params


def _check(params: SystemParams, where: str) -> None:
    from tendonarm.control.checks import check_scenario

    try:
        check_scenario(params)
    except ParameterError as exc:
        raise ParameterError(f"{where}{exc}") from None


def system_from_dict(data: dict[str, Any]) -> SystemParams:
    """Build ``SystemParams`` from a nested dict (the parsed TOML)."""
    data = dict(data)
    base_name = data.pop("preset", None)
    if base_name is not None:
        if not isinstance(base_name, str):
            raise ParameterError("'preset' must be a preset name (a string)")
        base = presets.make(base_name)
        return _merge(base, data, "")
    return _build(SystemParams, data, "")


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _field_names(cls: type) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def _check_keys(cls: type, data: dict[str, Any], prefix: str) -> None:
    allowed = set(_field_names(cls))
    for key in data:
        if key not in allowed:
            close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
            close += [a for a in allowed if a.lower() == key.lower() and a not in close]
            hint = f"did you mean {prefix + close[0]!r}? " if close else ""
            raise ParameterError(
                f"unknown key {prefix + key!r}; {hint}allowed here: {', '.join(sorted(allowed))}"
            )


def _renamed(exc: ParameterError, cls: type, prefix: str) -> ParameterError:
    """The message of a parameter class with ``ClassName.field`` written as the dotted key."""
    text = str(exc)
    if prefix:
        text = text.replace(f"{cls.__name__}.", prefix)
    elif cls is SystemParams:
        text = text.replace("SystemParams.", "")
        for f in dataclasses.fields(SystemParams):  # unambiguous section classes
            sub = _dataclass_in(_hints(SystemParams)[f.name])
            if sub is not None and sub is not SpringParams:
                text = text.replace(f"{sub.__name__}.", f"{f.name}.")
    return ParameterError(text)


def _dataclass_in(tp: Any) -> type | None:
    if dataclasses.is_dataclass(tp):
        return tp
    for arg in typing.get_args(tp):
        if dataclasses.is_dataclass(arg):
            return arg
    return None


def _convert(tp: Any, value: Any, key: str) -> Any:
    """Check a TOML value against a field's annotation and convert lists to tuples."""
    sub = _dataclass_in(tp)
    if sub is not None:
        if not isinstance(value, dict):
            raise ParameterError(f"{key!r} must be a table of {sub.__name__} fields")
        return _build(sub, value, key + ".")
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _convert(inner[0], value, key)
    if origin is typing.Literal:
        if value not in args:
            raise ParameterError(
                f"{key!r} must be one of {', '.join(map(repr, args))}, got {value!r}"
            )
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ParameterError(f"{key!r} must be a list, got {type(value).__name__} {value!r}")
        elem = args[0] if args else Any
        return tuple(_convert(elem, v, f"{key}[{i}]") for i, v in enumerate(value))
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParameterError(f"{key!r} must be a number, got {type(value).__name__} {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(
                f"{key!r} must be an integer, got {type(value).__name__} {value!r}"
            )
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ParameterError(f"{key!r} must be true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ParameterError(f"{key!r} must be a string, got {value!r}")
        return value
    return value


def _build(cls: type, data: dict[str, Any], prefix: str) -> Any:
    _check_keys(cls, data, prefix)
    hints = _hints(cls)
    missing = [
        f.name
        for f in dataclasses.fields(cls)
        if f.name not in data
        and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise ParameterError(
            f"missing key {prefix + missing[0]!r}; give it, or start from a preset with "
            'preset = "arm1x2"'
        )
    kwargs = {name: _convert(hints[name], value, prefix + name) for name, value in data.items()}
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ParameterError(f"{prefix or 'scenario'}: {exc}") from None
    except ParameterError as exc:
        raise _renamed(exc, cls, prefix) from None


def _merge(base: Any, data: dict[str, Any], prefix: str) -> Any:
    """``base`` with the TOML tables ``data`` applied (:func:`apply_changes`, keys named)."""
    return apply_changes(base, _checked_changes(base, data, prefix), on_error=_renamed)


def _checked_changes(base: Any, data: dict[str, Any], prefix: str) -> dict[str, Any]:
    """``data`` with its keys checked against ``base``'s fields and its values converted."""
    cls = type(base)
    _check_keys(cls, data, prefix)
    hints = _hints(cls)
    changes: dict[str, Any] = {}
    for name, value in data.items():
        current = getattr(base, name)
        if dataclasses.is_dataclass(current) and isinstance(value, dict):
            changes[name] = _checked_changes(current, value, prefix + name + ".")
        else:
            changes[name] = _convert(hints[name], value, prefix + name)
    return changes
