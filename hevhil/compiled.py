"""How the hot path is compiled: one decorator, and state and parameters as numpy records.

Every kernel of the plant's step and the ECU's control step (and the drive-cycle look-ups they
share) is a plain function under `jit` (numba's ``njit``, cached): compiled on its first call,
the machine code kept on disk beside the source (``__pycache__``, or ``NUMBA_CACHE_DIR``), so
the next process loads it instead of compiling; a change to any file of KERNEL_SOURCES compiles
everything again.
``NUMBA_DISABLE_JIT=1`` runs the very same functions as Python, for debugging (about ten times
slower than the plain Python before the records: not a way to run).

State and parameters live in numpy structured records (one-element arrays of a structured
dtype, fields by name, records nested as the parts are): a kernel reads ``p.j_e`` and writes
``s.w_e`` as Python would, the records cross into compiled code by reference, and a call from
Python costs about 0.5 us (a NamedTuple of 50 floats costs 4 us, being unboxed field by field).

- `record(dtype)` makes one zeroed record; `RecordView` lets Python read and write its fields
  as attributes (nested records as views, NaN as None where a field stands for "not yet").
- `params_dtype(obj)` / `params_record(obj)`: the record of a frozen parameter dataclass, field
  for field (bool as 0/1, a str by its index in the field's ``choices`` metadata, a nested
  dataclass as a nested record), so the laws keep their typed parameters and the kernels get
  numbers.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from numba import config as numba_config
from numba import njit
from numba.core import caching

F = TypeVar("F", bound=Callable[..., Any])
f8 = np.float64
# Every source a kernel's machine code depends on (folders: every module in them), relative
# to the folder holding the packages. numba invalidates a cached kernel only when its own
# file changes, not when a kernel it calls from another file does, nor a constant it took
# from one (ClutchState.LOCKED); the cache here is keyed on all of these files at once.
KERNEL_SOURCES = ("hevhil/compiled.py", "hevhil/numeric.py", "hevhil/runtime/drive_cycle.py",
                  "hevhil/protocol/tables.py", "plant_node", "ecu_node")


@functools.cache
def sources_stamp() -> str:
    """SHA-256 of every file of KERNEL_SOURCES (path and bytes), read once per process: by
    content, so a checkout, a copy or a shared folder that changes the files' times does not
    throw the cache away, and an edit anywhere among them does."""
    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for name in stamped_sources():
        digest.update(name.encode() + b"\0" + (root / name).read_bytes() + b"\0")
    return digest.hexdigest()


def stamped_sources() -> list[str]:
    """The files `sources_stamp` covers, relative to the folder holding the packages."""
    root = Path(__file__).resolve().parents[1]
    names: list[str] = []
    for name in KERNEL_SOURCES:
        path = root / name
        found = sorted(path.rglob("*.py")) if path.is_dir() else [path]
        names += [f.relative_to(root).as_posix() for f in found]
    return names


class _SourcesStamped:
    """A numba cache locator whose freshness stamp is `sources_stamp` (numba's own is the
    function's file's time and size)."""

    def get_source_stamp(self) -> Any:
        return sources_stamp()


class _CacheImpl(caching.CompileResultCacheImpl):
    # numba's own locators, in its order (NUMBA_CACHE_DIR, __pycache__, the user's cache)
    _locator_classes: list[Any] = [type(f"Stamped{cls.__name__}", (_SourcesStamped, cls), {})
                        for cls in (caching.UserProvidedCacheLocator,
                                    caching.InTreeCacheLocator,
                                    caching.UserWideCacheLocator)]


class _FunctionCache(caching.FunctionCache):
    _impl_class = _CacheImpl


def jit(fn: F) -> F:
    """numba's ``njit`` with its on-disk cache keyed on KERNEL_SOURCES: compiled once, kept
    on disk (uncompiled under ``NUMBA_DISABLE_JIT=1``: `fn` itself)."""
    compiled: Any = njit(fn)
    if hasattr(compiled, "py_func"):  # a dispatcher (not fn: the JIT is on)
        # what Dispatcher.enable_caching() sets, with our cache class (numba has no hook)
        compiled._cache = _FunctionCache(compiled.py_func)  # noqa: SLF001
    return compiled  # a dispatcher calls as fn


def record(dtype: np.dtype[Any]) -> np.ndarray:
    """One zeroed record of `dtype` (a one-element array: it crosses into kernels by
    reference). Uncompiled (``NUMBA_DISABLE_JIT=1``) it is a ``np.recarray``, whose elements
    read and write fields as attributes (``s.w_e``) the way compiled code does."""
    rec = np.zeros(1, dtype=dtype)
    return rec.view(np.recarray) if jit_disabled() else rec


def jit_disabled() -> bool:
    """Whether ``NUMBA_DISABLE_JIT`` is on (numba's config read it at import)."""
    return bool(vars(numba_config).get("DISABLE_JIT", 0))


def cache_dir() -> str:
    """``NUMBA_CACHE_DIR``, or '' where the cache sits beside the sources."""
    return str(vars(numba_config).get("CACHE_DIR", ""))


def fields(*names: str) -> list[tuple[str, type]]:
    """float64 fields, for a dtype's list."""
    return [(name, f8) for name in names]


class RecordView:
    """Attribute access to one record's fields: ``view.m0``, ``view.flight.t_cmd_prev = 450``.

    `optional` names fields where NaN stands for None ("not yet": no previous sample), read
    and written as None."""

    __slots__ = ("_rec", "_optional")

    def __init__(self, rec: Any, optional: Iterable[str] = ()) -> None:
        object.__setattr__(self, "_rec", rec)
        object.__setattr__(self, "_optional", frozenset(optional))

    def __getattr__(self, name: str) -> Any:
        rec = object.__getattribute__(self, "_rec")
        try:
            value = rec[name]
        except (KeyError, ValueError, IndexError):
            raise AttributeError(name) from None
        if isinstance(value, np.void):
            return RecordView(value, self._optional)
        if isinstance(value, np.ndarray):
            return value
        number = float(value)
        if name in self._optional and math.isnan(number):
            return None
        return number

    def __setattr__(self, name: str, value: Any) -> None:
        rec = object.__getattribute__(self, "_rec")
        if name not in (rec.dtype.names or ()):
            raise AttributeError(name)
        rec[name] = math.nan if value is None else value


def _leaf(value: Any, meta: dict[str, Any], name: str) -> float:
    if isinstance(value, str):
        choices = meta.get("choices")
        if choices is None:
            raise TypeError(f"{name}: a str parameter needs choices metadata")
        return float(choices.index(value))
    if isinstance(value, (bool, int, float, np.floating, np.integer)):
        return float(value)
    raise TypeError(f"{name}: expected a number, got {value!r}")


def params_dtype(obj: Any, extra: Iterable[str] = ()) -> np.dtype[Any]:
    """The record dtype of a parameter dataclass (nested dataclasses nest), with `extra`
    float fields after its own (derived values the kernels read)."""
    parts: list[tuple[str, Any]] = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            parts.append((f.name, params_dtype(value)))
        else:
            parts.append((f.name, f8))
    return np.dtype(parts + [(name, f8) for name in extra])


def _fill(rec: Any, obj: Any) -> None:
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            _fill(rec[f.name], value)
        else:
            rec[f.name] = _leaf(value, dict(f.metadata), f.name)


def params_record(obj: Any, **extra: float) -> np.ndarray:
    """A parameter dataclass as a one-element record (what the kernels take); `extra` adds
    derived fields (e.g. a property's value)."""
    rec = record(params_dtype(obj, extra))
    _fill(rec[0], obj)
    for name, value in extra.items():
        rec[0][name] = value
    return rec
