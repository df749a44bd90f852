"""The one validator of hevhil's YAML files (configuration, fault plans, sweep plans), on pydantic.

A file's schema is a pydantic model (`Section`) whose fields are annotated with a leaf
(`Number`, `Integer`, `Boolean`, `Choice`, `Points`: the value's type, unit and range) and
whose nested models are its sections; vehicle.yaml, scenario.yaml and controllers.yaml are
such typed models (`hevhil.config`). A schema may also be written as a nested dict of leaves
(the fault and sweep plans): `validate` makes it a model of the same kind and hands back a
dict.
Either way `ConfigError` says in one line which file and which dotted key is wrong: unknown
keys, missing keys, wrong types and out-of-range values all stop the program before anything
runs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Annotated, Any, TypeVar

from pydantic import BaseModel, ConfigDict, Field, ValidationError, create_model
from pydantic_core import core_schema

from hevhil.errors import ConfigError

SectionT = TypeVar("SectionT", bound="Section")


class _Leaf:
    """A schema leaf is pydantic metadata: its `check` is the whole validation of the value."""

    def check(self, value: Any) -> Any:
        raise NotImplementedError

    def __get_pydantic_core_schema__(self, _source: Any, _handler: Any) -> Any:
        return core_schema.no_info_plain_validator_function(self.check)


@dataclass(frozen=True)
class Number(_Leaf):
    """A real number with a unit and an inclusive range."""

    unit: str = ""
    min: float = -math.inf
    max: float = math.inf

    def check(self, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _Invalid(f"expected a number{self._range()}, got {value!r}")
        if not math.isfinite(value) or not self.min <= value <= self.max:
            raise _Invalid(f"expected a number{self._range()}, got {value!r}")
        return float(value)

    def _range(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        if math.isinf(self.min) and math.isinf(self.max):
            return f" (in{unit})" if unit else ""
        return f" between {self.min:g} and {self.max:g}{unit}"


@dataclass(frozen=True)
class Integer(_Leaf):
    """A whole number in an inclusive range."""

    min: int = -(2**63)
    max: int = 2**63 - 1

    def check(self, value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _Invalid(f"expected a whole number between {self.min} and {self.max}, "
                           f"got {value!r}")
        if not self.min <= value <= self.max:
            raise _Invalid(f"expected a whole number between {self.min} and {self.max}, "
                           f"got {value!r}")
        return value


@dataclass(frozen=True)
class Boolean(_Leaf):
    """true or false."""

    def check(self, value: Any) -> bool:
        if not isinstance(value, bool):
            raise _Invalid(f"expected true or false, got {value!r}")
        return value


@dataclass(frozen=True)
class Choice(_Leaf):
    """One of a fixed set of strings."""

    options: tuple[str, ...]

    def __init__(self, *options: str) -> None:
        object.__setattr__(self, "options", tuple(options))

    def check(self, value: Any) -> str:
        if value not in self.options:
            raise _Invalid(f"expected one of {', '.join(self.options)}, got {value!r}")
        return str(value)


@dataclass(frozen=True)
class Points(_Leaf):
    """A list of [x, y] pairs with x strictly increasing (a drive cycle, a map)."""

    x: Number
    y: Number
    min_len: int = 2

    def check(self, value: Any) -> list[tuple[float, float]]:
        if not isinstance(value, (list, tuple)) or len(value) < self.min_len:
            raise _Invalid(f"expected a list of at least {self.min_len} [x, y] pairs, "
                           f"got {value!r}")
        points: list[tuple[float, float]] = []
        for i, pair in enumerate(value):
            if not isinstance(pair, (list, tuple)) or len(pair) != 2:
                raise _Invalid(f"item {i}: expected an [x, y] pair, got {pair!r}")
            x, y = self._item(i, pair)
            if points and x <= points[-1][0]:
                raise _Invalid(f"item {i}: x must increase, got {x:g} after {points[-1][0]:g}")
            points.append((x, y))
        return points

    def _item(self, i: int, pair: Sequence[Any]) -> tuple[float, float]:
        try:
            return self.x.check(pair[0]), self.y.check(pair[1])
        except _Invalid as exc:
            raise _Invalid(f"item {i}: {exc}") from None


class _Invalid(ValueError):
    """A value does not fit its schema leaf (turned into ConfigError with the key)."""


class Section(BaseModel):
    """A file or a section of one: its keys are attributes (frozen), unknown keys are refused."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=False)


def checked(model: type[SectionT], data: Any, where: str, prefix: str = "") -> SectionT:
    """`data` validated as `model`; a ConfigError naming `where` and the dotted key."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_one_line(exc, model, where, prefix)) from None


def _one_line(exc: ValidationError, model: type[BaseModel], where: str, prefix: str) -> str:
    """The first problem in file order (a section's unknown keys before its fields)."""
    error = min(exc.errors(), key=lambda e: _file_order(model, e["loc"]))
    loc = [str(part) for part in error["loc"]]
    key = prefix + ".".join(loc)
    if error["type"] == "missing":
        return f"{where}: {key}: missing value"
    if error["type"] == "extra_forbidden":
        names = ", ".join(_fields(_section(model, loc[:-1])))
        return f"{where}: {key}: unknown key (expected one of {names})"
    if error["type"] == "value_error":
        return f"{where}: {key}: {error['ctx']['error']}"
    return f"{where}: {key or 'top level'}: expected a mapping of keys, got {error['input']!r}"


def _fields(model: type[BaseModel]) -> list[str]:
    return [field.alias or name for name, field in model.model_fields.items()]


def _section(model: type[BaseModel], loc: list[str]) -> type[BaseModel]:
    for part in loc:
        model = next(f.annotation for n, f in model.model_fields.items()
                     if (f.alias or n) == part)  # type: ignore[assignment]
    return model


def _file_order(model: type[BaseModel], loc: tuple[int | str, ...]) -> tuple[int, ...]:
    order = []
    for part in loc:
        names = _fields(model) if isinstance(model, type) else []
        if str(part) not in names:
            order.append(-1)  # an unknown key: said before the section's own keys
            break
        order.append(names.index(str(part)))
        model = _section(model, [str(part)])
    return tuple(order)


def _model(schema: Mapping[str, Any]) -> type[Section]:
    """A Section model of a dict schema (fields named by position and keyed by alias, so any
    key works: `for`, `cases[0]`)."""
    fields: dict[str, Any] = {}
    for i, (key, leaf) in enumerate(schema.items()):
        annotation = _model(leaf) if isinstance(leaf, Mapping) else Annotated[Any, leaf]
        fields[f"f{i}"] = (annotation, Field(alias=key))
    return create_model("Schema", __base__=Section, **fields)


def validate(data: Any, schema: Mapping[str, Any], where: str, prefix: str = "") -> dict[str, Any]:
    """Check `data` against a dict schema; return a plain nested dict of checked values."""
    model = _model(schema)
    dumped: dict[str, Any] = checked(model, data, where, prefix).model_dump(by_alias=True)
    return dumped
