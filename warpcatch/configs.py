"""Typed configs: one way from config dataclasses to checks, TOML, JSON manifests and flags.

Every configuration in warpcatch is a frozen dataclass deriving from :class:`Config`. Its
fields say what they accept with :func:`spec` (range, choices, tuple length, whether
infinity is allowed); a config checks and normalises itself when it is built (also by
``dataclasses.replace``), so an impossible value never reaches the simulator or torch::

    @dataclasses.dataclass(frozen=True)
    class FlightsConfig(Config):
        n: int = spec(10_000, lo=1, hi=1_000_000, help="number of flights")

What a field accepts follows its annotation: ``int`` (an integer, not a float or bool),
``float`` (a finite number; ``allow_inf=True`` admits +-inf), ``bool``, ``str``, ``tuple``
(a list or tuple; numbers in it are checked like floats), ``X | None``, and a nested config
(a table in TOML, an object in JSON). Values are layered by :func:`resolve`: the defaults,
then a recipe (``base``), then a TOML table, then the flags a user typed. Each layer is read
by :func:`from_dict`, which names the source of a bad value in its one-line error::

    run.toml: [ppo] batch_size = 0: must be >= 1
    --lr nan: must be a finite number

:func:`add_flags` builds ``--kebab-case`` flags for chosen fields (default: not given, so a
flag only overrides when typed); :func:`flag_layer` reads them back; :func:`to_dict` writes a
config as plain data for TOML or a JSON manifest (non-finite numbers as the strings
``"inf"``/``"-inf"``, which :func:`from_dict` reads back), so a config round-trips through
both.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from warpcatch.errors import WarpcatchError

_MISSING = dataclasses.MISSING


class ConfigValueError(WarpcatchError):
    """A config field with a value it does not accept (``field``, ``value``, ``problem``)."""

    def __init__(self, owner: str, field: str, value, problem: str):
        self.owner, self.field, self.value, self.problem = owner, field, value, problem
        super().__init__(f"{owner}.{field} = {_show(value)}: {problem}")


def _show(value) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def spec(default=_MISSING, *, lo=None, hi=None, lo_open: bool = False, hi_open: bool = False, choices=None,
         length: int | None = None, allow_inf: bool = False, help: str | None = None,
         default_factory: Callable | None = None):
    """A dataclass field with its checks (see the module docstring).

    ``lo``/``hi`` bound a number (or every number of a tuple), inclusive unless
    ``lo_open``/``hi_open``; ``choices`` lists the accepted values of a string; ``length``
    fixes a tuple's length.
    """
    meta = {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open, "choices": choices, "length": length,
            "allow_inf": allow_inf, "help": help}
    if default_factory is not None:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    if dataclasses.is_dataclass(default) and not isinstance(default, type):
        return dataclasses.field(default_factory=lambda: default, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _is_config_type(t) -> bool:
    return isinstance(t, type) and dataclasses.is_dataclass(t)


def _unwrap_optional(hint):
    """(inner type, None allowed) of ``X | None`` / ``Optional[X]``; other hints unchanged."""
    origin = typing.get_origin(hint)
    if origin is typing.Union or (hasattr(types, "UnionType") and isinstance(hint, types.UnionType)):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1:
            return args[0], True
    return hint, False


_HINTS: dict[type, dict] = {}


def hints(cls) -> dict:
    """Field name -> (type, None allowed), resolved once per config class."""
    if cls not in _HINTS:
        raw = typing.get_type_hints(cls)
        _HINTS[cls] = {f.name: _unwrap_optional(raw.get(f.name, Any)) for f in dataclasses.fields(cls)}
    return _HINTS[cls]


def _number(value, meta, *, integer: bool) -> float | int:
    if isinstance(value, bool):
        raise ValueError("expected a number, not true/false")
    if (isinstance(value, str) and not integer
            and value.strip().lower() in ("inf", "+inf", "-inf", "infinity", "-infinity")):
        value = float(value)  # how to_dict writes infinity into JSON
    if integer:
        if not isinstance(value, int):
            raise ValueError("expected an integer")
        x = value
    else:
        if not isinstance(value, (int, float)):
            raise ValueError("expected a number")
        x = float(value)
        if math.isnan(x):
            raise ValueError("must be a finite number, not NaN")
        if math.isinf(x) and not meta.get("allow_inf"):
            raise ValueError("must be a finite number")
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and (x <= lo if meta.get("lo_open") else x < lo):
        raise ValueError(f"must be {'>' if meta.get('lo_open') else '>='} {lo:g}")
    if hi is not None and (x >= hi if meta.get("hi_open") else x > hi):
        raise ValueError(f"must be {'<' if meta.get('hi_open') else '<='} {hi:g}")
    return x


def _coerce(value, typ, nullable: bool, meta: dict, default, where: str):
    """``value`` checked (and normalised: list -> tuple, int -> float) against one field."""
    if value is None:
        if nullable:
            return None
        raise ValueError("must not be empty (none)")
    if _is_config_type(typ):
        if isinstance(value, typ):
            return value
        if isinstance(value, Mapping):
            return from_dict(typ, value, source=where)
        raise ValueError(f"expected a table of {typ.__name__} fields")
    if typ is bool:
        if not isinstance(value, bool):
            raise ValueError("expected true or false")
        return value
    if typ is int:
        return _number(value, meta, integer=True)
    if typ is float:
        return _number(value, meta, integer=False)
    if typ is str:
        if not isinstance(value, str):
            raise ValueError("expected a string")
        choices = meta.get("choices")
        if choices and value not in choices:
            raise ValueError(f"must be one of {', '.join(map(str, choices))}")
        return value
    if typ is tuple or typing.get_origin(typ) is tuple:
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
            raise ValueError("expected a list")
        items = tuple(value)
        if meta.get("length") is not None and len(items) != meta["length"]:
            raise ValueError(f"expected {meta['length']} values, got {len(items)}")
        sample = default if isinstance(default, tuple) and default else ()
        numeric = bool(sample) and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in sample)
        ints = numeric and all(isinstance(x, int) for x in sample)
        elem = typing.get_args(typ)[:1]  # tuple[float, ...]: numbers even where the default is empty
        if elem and elem[0] in (int, float):
            numeric, ints = True, elem[0] is int
        if numeric:
            items = tuple(_number(x, meta, integer=ints) if ints else _number(x, meta, integer=False) for x in items)
        elif sample and all(isinstance(x, str) for x in sample):
            if not all(isinstance(x, str) for x in items):
                raise ValueError("expected a list of strings")
            choices = meta.get("choices")
            bad = [x for x in items if choices and x not in choices]
            if bad:
                raise ValueError(f"{bad[0]!r} is not one of {', '.join(map(str, choices))}")
        return items
    return value


class Config:
    """Base of every config dataclass: checks and normalises its fields when built."""

    def __post_init__(self):
        validate(self)


def _field_default(f: dataclasses.Field):
    if f.default is not _MISSING:
        return f.default
    if f.default_factory is not _MISSING:  # type: ignore[misc]
        return f.default_factory()  # type: ignore[misc]
    return None


def validate(cfg) -> None:
    """Check every field of ``cfg`` in place (raises :class:`ConfigValueError`)."""
    cls = type(cfg)
    h = hints(cls)
    for f in dataclasses.fields(cls):
        typ, nullable = h[f.name]
        value = getattr(cfg, f.name)
        try:
            new = _coerce(value, typ, nullable, dict(f.metadata), _field_default(f), f"{cls.__name__}.{f.name}")
        except ValueError as e:
            raise ConfigValueError(cls.__name__, f.name, value, str(e)) from None
        if new is not value:
            object.__setattr__(cfg, f.name, new)
    check = getattr(cfg, "check", None)
    if callable(check):  # cross-field rules of the config class
        problem = check()
        if problem:
            field, message = problem
            raise ConfigValueError(cls.__name__, field, getattr(cfg, field), message)


# --- layers -------------------------------------------------------------------------------
Source = str | Callable[[str], str]


def _label(source: Source, key: str) -> str:
    return source(key) if callable(source) else source


def from_dict(cls, data: Mapping, *, base=None, source: Source = "") -> Any:
    """``cls`` (or ``base`` with fields replaced) from plain data; one-line errors naming ``source``.

    ``source`` labels the layer in messages: a string (``"run.toml: [ppo]"``) or a function of
    the field name (a flag layer names the flag).
    """
    if not isinstance(data, Mapping):
        raise WarpcatchError(f"{_label(source, '')}: expected a table of {cls.__name__} fields".lstrip(": "))
    names = {f.name for f in dataclasses.fields(cls)}
    bad = sorted(set(data) - names)
    if bad:
        where = _label(source, bad[0]).rstrip("=")
        sep = " " if where.endswith("]") else ": "
        raise WarpcatchError(f"{where + sep if where else ''}unknown {cls.__name__} option(s) {', '.join(bad)}; "
                             f"options are {', '.join(sorted(names))}")
    h = hints(cls)
    nested = {}
    plain = {}
    for k, v in data.items():
        typ, _ = h[k]
        if _is_config_type(typ) and isinstance(v, Mapping):
            inner_base = getattr(base, k) if base is not None else None
            nested[k] = from_dict(typ, v, base=inner_base, source=_nested_source(source, k))
        else:
            plain[k] = v
    try:
        if base is None:
            return cls(**plain, **nested)
        return dataclasses.replace(base, **plain, **nested)
    except ConfigValueError as e:
        if e.owner != cls.__name__:
            raise
        raise WarpcatchError(_where(source, e.field, f"{_show(e.value)}: {e.problem}", cls)) from None
    except TypeError as e:  # a required field missing
        raise WarpcatchError(f"{_label(source, '')}: {e}") from None


def _where(source: Source, field: str, fault: str, cls) -> str:
    """One line: where a value came from, which field, and what is wrong with it."""
    if callable(source):  # a flag: "--lr nan: must be a finite number"; "--task key='x': ..."
        label = source(field)
        return f"{label}{'' if label.endswith('=') else ' '}{fault}"
    if not source:
        return f"{cls.__name__}.{field} = {fault}"
    sep = " " if source.endswith("]") else ": "
    return f"{source}{sep}{field} = {fault}"


def _nested_source(source: Source, key: str) -> Source:
    if callable(source):
        return lambda k: source(f"{key}.{k}")
    if source.endswith("]"):  # "run.toml: [task]" -> "run.toml: [task.throw]"
        return f"{source[:-1]}.{key}]"
    return f"{source} [{key}]" if source else f"[{key}]"


def resolve(cls, *, base=None, layers: Sequence[tuple[Source, Mapping | None]] = ()) -> Any:
    """Defaults (or ``base``), then each (source, data) layer in order: later layers win."""
    cfg = base if base is not None else cls()
    for source, data in layers:
        if data:
            cfg = from_dict(cls, data, base=cfg, source=source)
    return cfg


def to_dict(cfg, *, json_safe: bool = True) -> dict:
    """A config as plain nested data (tuples as lists); with ``json_safe`` +-inf as strings.

    ``None`` values are kept (JSON); :func:`to_toml` drops them (TOML has no null).
    """
    out = {}
    for f in dataclasses.fields(cfg):
        out[f.name] = _plain_value(getattr(cfg, f.name), json_safe)
    return out


def _plain_value(v, json_safe: bool):
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return to_dict(v, json_safe=json_safe)
    if isinstance(v, (tuple, list)):
        return [_plain_value(x, json_safe) for x in v]
    if isinstance(v, float) and json_safe and not math.isfinite(v):
        return "inf" if v > 0 else ("-inf" if v < 0 else "nan")
    return v


def to_toml(cfg) -> str:
    """A config as a TOML document (nested configs as tables; ``None`` fields left out)."""
    import tomli_w

    def drop_none(d):
        return {k: drop_none(v) if isinstance(v, dict) else v for k, v in d.items() if v is not None}

    return tomli_w.dumps(drop_none(to_dict(cfg, json_safe=False)))


# --- flags --------------------------------------------------------------------------------
def _flag_type(typ, nullable: bool, default):
    def parse_scalar(text: str, t):
        s = text.strip()
        if nullable and s.lower() in ("none", "null"):
            return None
        if t is int:
            try:
                return int(s)
            except ValueError:
                raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if t is float:
            try:
                return float(s)
            except ValueError:
                raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        return s

    if typ is tuple or typing.get_origin(typ) is tuple:
        elem = type(default[0]) if isinstance(default, tuple) and default else (typing.get_args(typ)[:1] or (str,))[0]
        elem = float if elem is float else (int if elem is int else str)

        def parse_tuple(text: str):
            return tuple(parse_scalar(x, elem) for x in text.split(",") if x.strip())

        return parse_tuple
    return lambda text: parse_scalar(text, typ)


def add_flags(parser, cls, fields: Sequence[str] | Mapping[str, str], *, prefix: str, defaults=None) -> None:
    """``--kebab-case`` flags for ``fields`` of ``cls`` (a mapping renames: field -> flag).

    A flag's value lands in ``args`` under ``"{prefix}.{field}"`` only when typed (so it
    overrides the layers below it and nothing else); read it back with :func:`flag_layer`.
    Help shows the default from ``defaults`` (a config instance, e.g. the recipe's).
    """
    names = dict(fields) if isinstance(fields, Mapping) else {f: f.replace("_", "-") for f in fields}
    h = hints(cls)
    by_name = {f.name: f for f in dataclasses.fields(cls)}
    shown = defaults if defaults is not None else None
    for field, flag in names.items():
        f = by_name[field]
        typ, nullable = h[field]
        meta = f.metadata
        dflt = getattr(shown, field) if shown is not None else _field_default(f)
        help_ = (meta.get("help") or field.replace("_", " ")) + f" (default {_fmt_default(dflt)})"
        dest = f"{prefix}.{field}"
        if typ is bool:
            parser.add_argument(f"--{flag}", dest=dest, action=argparse.BooleanOptionalAction,
                                default=argparse.SUPPRESS, help=help_)
            continue
        kw = {}
        if typ is str and meta.get("choices"):
            kw["choices"] = list(meta["choices"])
        parser.add_argument(f"--{flag}", dest=dest, type=_flag_type(typ, nullable, dflt), default=argparse.SUPPRESS,
                            metavar=field.upper(), help=help_, **kw)


def _fmt_default(v) -> str:
    if isinstance(v, tuple):
        return ",".join(_fmt_default(x) for x in v)
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def flag_layer(args, cls, fields: Sequence[str] | Mapping[str, str], *, prefix: str) -> tuple[Source, dict]:
    """The (source, data) layer of the flags :func:`add_flags` made, only those typed."""
    names = dict(fields) if isinstance(fields, Mapping) else {f: f.replace("_", "-") for f in fields}
    ns = vars(args)
    data = {f: ns[f"{prefix}.{f}"] for f in names if f"{prefix}.{f}" in ns}

    def source(field: str) -> str:
        return f"--{names.get(field.split('.')[0], field)}"

    return source, data


SEED_MAX = 2**31 - 1  # every seed, typed or in a config: 0 ..= this (numpy, torch and Warp all take it)


def int_flag(lo: int = 1, hi: int | None = None):
    """An argparse type for a plain integer flag outside any config: ``lo`` <= value <= ``hi``."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if v < lo or (hi is not None and v > hi):
            raise argparse.ArgumentTypeError(f"must be >= {lo}" + (f" and <= {hi}" if hi is not None else "")
                                             + f", got {v}")
        return v

    return parse


def parse_assignments(items: Sequence[str], flag: str) -> dict:
    """``KEY=VALUE`` strings (VALUE in TOML syntax) -> dict; a malformed one is a one-line error."""
    import tomllib

    out = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise WarpcatchError(f"{flag} {item!r}: expected KEY=VALUE")
        try:
            out[key.strip()] = tomllib.loads(f"v = {value.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            raise WarpcatchError(f"{flag} {item!r}: {value.strip()!r} is not a TOML value (quote strings)") from None
    return out


def toml_tables(path, allowed: Sequence[str]) -> dict:
    """A TOML file whose top level holds only the tables ``allowed``; one-line errors name it."""
    from warpcatch.io_util import load_toml

    doc = load_toml(path)
    bad = sorted(set(doc) - set(allowed))
    if bad:
        raise WarpcatchError(f"{path}: unknown table(s) {', '.join(bad)}; use {', '.join(f'[{t}]' for t in allowed)}")
    for name, table in doc.items():
        if not isinstance(table, dict):
            raise WarpcatchError(f"{path}: {name} must be a table ([{name}]), not a value")
    return doc
