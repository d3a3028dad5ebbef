"""
One definition per parameter: key, type, default, unit, bounds and a one-line description.

A parameter group is a frozen dataclass whose fields are declared with :func:`parameter`; each
such field carries a :class:`Param` in its metadata. From that one declaration come

- the validation (:func:`build`), with messages that name the parameter and what is allowed;
- the ROS parameter descriptors of the nodes (``nodes/parameters.py``): description, range,
  read-only;
- the reference tables of ``docs/parameters.md`` (``app/param_docs.py``, kept current by a
  test).

Examples
--------
>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Motor:
...     resistance: float = parameter(description="R, terminal resistance", unit="Ω", low=0.0)
...     inductance: float = parameter(0.0, description="L", unit="H", low=0.0,
...                                   low_inclusive=True)
>>> Motor(**build(Motor, {"resistance": 0.35}, prefix="m."))
Motor(resistance=0.35, inductance=0.0)
>>> build(Motor, {}, prefix="m.")
Traceback (most recent call last):
...
sea_diagnostics.core.validation.ParameterError: m.resistance is missing; it must be a number > 0 Ω

"""
from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Mapping
from types import MappingProxyType

from .validation import (ParameterError, describe_range, flatten, require_bool,
                         require_choice, require_float, require_int)

__all__ = ["KINDS", "REQUIRED", "Param", "build", "build_exact", "keys_of", "parameter",
           "params_of"]


class _Required:
    """The default of a parameter that has none: it must be given."""

    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED = _Required()
"""Default of a parameter that must be given."""

KINDS = ("float", "int", "bool", "choice", "float_list", "choice_list", "name_list")
"""What a parameter holds: a number, an integer, a flag, one of ``choices``, a list of
numbers, a non-empty subset of ``choices``, or a list of names."""


@dataclasses.dataclass(frozen=True)
class Param:
    """
    The definition of one parameter.

    Attributes
    ----------
    key : str
        Name within its group, dotted (``filter.cutoff_hz``); a node prefixes per-joint keys
        with ``<joint>.``.
    kind : str
        One of :data:`KINDS`.
    default : object
        Value when the parameter is not given, or :data:`REQUIRED`.
    description : str
        One line, without the unit.
    unit : str
        SI unit of the value (of each element of a list); empty when dimensionless.
    low, high : float or None
        Bounds; ``None`` means unbounded. For ``int``, ``low`` is the least value.
    low_inclusive, high_inclusive : bool
        Whether a bound itself is allowed.
    high_of : callable or None
        An upper bound that depends on other parameters: called with the values validated so
        far (attribute name -> value); ``high_text`` says it in words.
    high_text : str
        That bound in words (``sample_rate_hz / 2``).
    choices : tuple of str
        Allowed values of ``choice`` and ``choice_list``.
    read_only : bool
        Whether a running node refuses to change it.
    attribute : str
        Name of the dataclass field (``filter_cutoff_hz``); ``key`` with ``_`` for ``.`` by
        default.

    """

    key: str
    kind: str
    default: object
    description: str
    unit: str = ""
    low: float | None = None
    low_inclusive: bool = False
    high: float | None = None
    high_inclusive: bool = True
    high_of: Callable[[Mapping], float] | None = dataclasses.field(default=None, compare=False)
    high_text: str = ""
    choices: tuple = ()
    read_only: bool = False
    attribute: str = ""

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"{self.key}: kind must be one of {', '.join(KINDS)}, "
                             f"got {self.kind!r}")

    @property
    def required(self) -> bool:
        """Whether the parameter has no default."""
        return self.default is REQUIRED

    def allowed(self) -> str:
        """
        Describe what is allowed, in words, as the docs and the ROS descriptors state it.

        Examples
        --------
        >>> Param("cutoff_hz", "float", 5.0, "cutoff", "Hz", low=0.0,
        ...       high_text="sample_rate_hz / 2").allowed()
        '> 0 Hz and < sample_rate_hz / 2'

        """
        if self.kind in ("float", "float_list"):
            bounded = self.low is not None or self.high is not None
            text = describe_range(self.unit, self.low, self.low_inclusive, self.high,
                                  self.high_inclusive) if bounded else ""
            if self.high_text:
                text = f"{text} and < {self.high_text}" if self.low is not None \
                    else f"< {self.high_text}"
            if self.kind == "float_list":
                return "list of finite numbers" + (f", each {text}" if text else "")
            return text or "any finite number"
        if self.kind == "int":
            return f"integer >= {int(self.low or 0)}"
        if self.kind == "bool":
            return "true | false"
        if self.kind == "choice":
            return " | ".join(self.choices)
        if self.kind == "choice_list":
            return "non-empty subset of " + ", ".join(self.choices)
        return "non-empty list of distinct names"

    def missing_message(self, name: str) -> str:
        """Return the error message for a required parameter that was not given."""
        what = f"a number {self.allowed()}" if self.kind == "float" else self.allowed()
        return f"{name} is missing; it must be {what}"

    def check(self, value, name: str, validated: Mapping | None = None):
        """
        ``value`` converted, or :class:`ParameterError` naming ``name``.

        Parameters
        ----------
        value : object
            The value as given, to check and convert.
        name : str
            Full name for the message (``sea_joint.k_eq``).
        validated : Mapping
            Values of the group validated so far, by attribute, for ``high_of``.

        """
        if self.kind == "float":
            high, inclusive = self.high, self.high_inclusive
            if self.high_of is not None:
                high, inclusive = self.high_of(validated or {}), False
            return require_float(name, value, self.unit, low=self.low,
                                 low_inclusive=self.low_inclusive, high=high,
                                 high_inclusive=inclusive)
        if self.kind == "int":
            return require_int(name, value, low=int(self.low or 0))
        if self.kind == "bool":
            return require_bool(name, value)
        if self.kind == "choice":
            return require_choice(name, value, self.choices)
        if self.kind == "float_list":
            if isinstance(value, str) or not isinstance(value, (list, tuple)):
                raise ParameterError(f"{name} must be a list of numbers, got {value!r}")
            return tuple(require_float(name, v, self.unit, low=self.low,
                                       low_inclusive=self.low_inclusive, high=self.high,
                                       high_inclusive=self.high_inclusive) for v in value)
        raise TypeError(f"{self.key}: a {self.kind} parameter is checked by its group")


def parameter(default=REQUIRED, *, description: str, kind: str = "float", key: str = "",
              **spec):
    """
    Make a dataclass field that defines a parameter; ``spec`` are :class:`Param`'s attributes.

    The key defaults to the field's name, the default to ``default``; a field without a
    default is :data:`REQUIRED`.
    """
    meta = {"param": dict(key=key, kind=kind, description=description, **spec)}
    if default is REQUIRED:
        return dataclasses.field(metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


@functools.cache
def params_of(cls) -> tuple:
    """Return the :class:`Param` of every parameter field of dataclass ``cls``, in field order."""
    out = []
    for f in dataclasses.fields(cls):
        spec = f.metadata.get("param")
        if spec is None:
            continue
        default = REQUIRED if f.default is dataclasses.MISSING else f.default
        out.append(Param(**dict(spec, key=spec["key"] or f.name), default=default,
                         attribute=f.name))
    return tuple(out)


def keys_of(cls) -> tuple:
    """Keys of the parameters of ``cls``."""
    return tuple(p.key for p in params_of(cls))


def build(cls, flat: Mapping, prefix: str = "", unused: Mapping = MappingProxyType({})) -> dict:
    """
    Validate the parameters of ``cls`` in ``flat`` (dotted keys): attribute -> value.

    Absent keys take their defaults; a :data:`REQUIRED` one that is absent, and any value
    out of its range, raise :class:`ParameterError` named ``prefix + key``. Keys of ``flat``
    that are not parameters of ``cls`` are ignored: the caller decides what else is allowed.
    ``unused`` maps the keys of required parameters that nothing will read (a constraint that
    is off) to the value they take when absent; given, they are still checked.
    """
    values = {}
    for p in params_of(cls):
        if p.key in flat:
            values[p.attribute] = p.check(flat[p.key], prefix + p.key, values)
        elif p.required and p.key in unused:
            values[p.attribute] = unused[p.key]
        elif p.required:
            raise ParameterError(p.missing_message(prefix + p.key))
        else:
            values[p.attribute] = p.default
    return values


def build_exact(cls, mapping: Mapping, prefix: str = "") -> dict:
    """
    Apply :func:`build` to ``mapping`` (nested or dotted keys), refusing unknown keys.

    A key that is not a parameter of ``cls`` is refused with the list of those that are.
    """
    flat = flatten(mapping)
    keys = keys_of(cls)
    unknown = sorted(set(flat) - set(keys))
    if unknown:
        raise ParameterError(f"{prefix}{unknown[0]} is not a parameter here; allowed: "
                             f"{', '.join(sorted(keys))}")
    return build(cls, flat, prefix)
