"""One code path for one vehicle and for ``N``: the controllers' arithmetic on components.

The controllers of this package are written, like the dynamics of
:mod:`locsafe_core.sim.quadrotor`, component by component: a state is handed
to the control laws as its 17 numbers, a command as its 3 or 4. For one
vehicle those numbers are Python floats; for ``N`` vehicles they are ``(N,)``
arrays (or floats, for a command shared by all). The same lines of code run
on both. Numpy's per-call overhead on tiny arrays would otherwise make one
vehicle many times slower than plain Python.

The few operations that floats and arrays spell differently come from an
:class:`Arithmetic`: :data:`SCALAR` for floats, :data:`ARRAY` for arrays.
Every one of them rounds each element the same way on both, so one vehicle
controlled alone gets exactly, bit for bit, what it gets inside a batch:

- ``+ - * /``, comparisons, ``sqrt``, ``floor``, ``minimum`` and ``maximum``
  are exact or correctly rounded, whichever type runs them;
- the transcendental functions (``sin``, ``cos``, ``arctan2``, ``arcsin``,
  ``hypot``) are numpy's ufuncs in :data:`ARRAY`. In :data:`SCALAR` each is
  Python's :mod:`math` function where that returns exactly what the ufunc
  returns (checked once, on import, over a fixed set of arguments: both call
  the C library on most builds, but numpy may use its own SIMD routines, such
  as SVML on AVX-512 machines), and otherwise the ufunc itself called on a
  float (the same inner loop as on an array element, some ten times slower).

``where(condition, a, b)`` evaluates both branches in both modes, so a
branch must not fail where it is not taken (divide by a guarded denominator).
"""

from __future__ import annotations

import math
from typing import Any, Callable, NamedTuple, Sequence

import numpy as np


def _choose(condition, if_true, if_false):
    return if_true if condition else if_false


# min and max of two floats as numpy's minimum and maximum take them (a NaN wins), and a
# clip as maximum then minimum; several times cheaper than the builtins min and max.
def _minimum(a: float, b: float) -> float:
    return a if a <= b or a != a else b


def _maximum(a: float, b: float) -> float:
    return a if a >= b or a != a else b


def _clip(value: float, lo: float, hi: float) -> float:
    value = value if value >= lo or value != value else lo
    return value if value <= hi or value != value else hi


def _clip_array(value, lo, hi):
    return np.minimum(np.maximum(value, lo), hi)


def _every_array(condition) -> bool:
    # np.all without its Python-level dispatch, a few times cheaper on a small array
    return bool(np.logical_and.reduce(condition, axis=None))


def _on_float(ufunc: np.ufunc) -> Callable[..., float]:
    def call(*args: float) -> float:
        return float(ufunc(*args))

    call.__name__ = ufunc.__name__
    return call


def _agreement_arguments(arity: int, unit: bool) -> list[np.ndarray]:
    """Fixed arguments for comparing a float function with its ufunc: the angles, sines and
    quaternion products a controller meets, from 1e-9 to 10 in size, both signs, and 0
    (inside ``[-1, 1]`` if ``unit``)."""
    rng = np.random.default_rng(20240501)
    size = np.concatenate([rng.uniform(-1.0, 1.0, 1500), rng.normal(0.0, 3.0, 500),
                           rng.normal(0.0, 1.0, 500) * 10.0 ** rng.uniform(-9, 0, 500), [0.0, 1.0, -1.0]])
    if unit:
        size = np.concatenate([np.sin(size), [1.0, -1.0]])
    return [size] if arity == 1 else [size, np.roll(size, 7)]


def _float_function(function: Callable[..., float], ufunc: np.ufunc, unit: bool = False) -> Callable[..., float]:
    """``function`` if it returns bit for bit what ``ufunc`` returns on an array, else the ufunc on floats."""
    args = _agreement_arguments(ufunc.nin, unit)
    expected = ufunc(*args)
    got = np.array([function(*a) for a in zip(*(x.tolist() for x in args))])
    same = np.array_equal(got.view(np.int64), expected.view(np.int64))
    return function if same else _on_float(ufunc)


class Arithmetic(NamedTuple):
    """The elementwise operations whose spelling differs between floats and arrays.

    ``clip(value, lo, hi)`` is ``minimum(maximum(value, lo), hi)``; ``every(condition)``
    is whether it holds for every vehicle.
    """

    minimum: Callable
    maximum: Callable
    clip: Callable
    where: Callable
    every: Callable
    sqrt: Callable
    floor: Callable
    sin: Callable
    cos: Callable
    arctan2: Callable
    arcsin: Callable
    hypot: Callable


#: One vehicle: every component a Python float.
SCALAR = Arithmetic(_minimum, _maximum, _clip, _choose, bool, math.sqrt, math.floor, _float_function(math.sin, np.sin),
                    _float_function(math.cos, np.cos), _float_function(math.atan2, np.arctan2),
                    _float_function(math.asin, np.arcsin, unit=True), _float_function(math.hypot, np.hypot))
#: ``N`` vehicles: components are ``(N,)`` arrays (floats broadcast).
ARRAY = Arithmetic(np.minimum, np.maximum, _clip_array, np.where, _every_array, np.sqrt, np.floor, np.sin, np.cos,
                   np.arctan2, np.arcsin, np.hypot)


def columns(array: np.ndarray) -> list[np.ndarray]:
    """The columns of ``(N, k)`` ``array`` as ``k`` contiguous ``(N,)`` arrays (one copy)."""
    flipped = array.T
    return list(flipped if flipped.flags.c_contiguous else np.ascontiguousarray(flipped))


def stack(components: Sequence[Any], n: int) -> np.ndarray:
    """``(n, k)`` array of ``k`` components, each ``(n,)`` or a float broadcast to all vehicles.

    Filled component-major and returned as a transposed view, so that
    :func:`columns` of it is free.
    """
    out = np.empty((len(components), n))
    for i, value in enumerate(components):
        out[i] = value
    return out.T


# --------------------------------------------------------------------------- inputs

def check_finite(name: str, value: np.ndarray) -> None:
    """ValueError naming ``name`` and the first non-finite entry of ``value``, if any."""
    # one sum is much cheaper than isfinite(...).all() and is non-finite whenever an entry is
    total = float(np.add.reduce(value, axis=None))
    if not math.isfinite(total) and not np.all(np.isfinite(value)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(value))[0])
        raise ValueError(f"{name} must be finite, got {np.asarray(value)[bad]!r} at index {bad}")


def state_components(state: np.ndarray, size: int) -> tuple[list, int, Arithmetic]:
    """A checked state ``(size,)`` (one vehicle) or ``(N, size)`` as ``(components, N, ops)``:
    ``size`` floats and :data:`SCALAR`, or ``size`` ``(N,)`` arrays and :data:`ARRAY`."""
    state = np.asarray(state, dtype=float)
    if state.ndim not in (1, 2) or state.shape[-1] != size:
        raise ValueError(f"state must have shape ({size},) or (N, {size}), got {state.shape}")
    if state.ndim == 1:
        x = state.tolist()
        if not math.isfinite(sum(x)):  # a sum is non-finite whenever an entry is; only then look closer
            check_finite("state", state)
        return x, 1, SCALAR
    check_finite("state", state)
    return columns(state), state.shape[0], ARRAY


def command_components(name: str, value, n: int, width: int, ops: Arithmetic):
    """A checked command as components: ``width`` of them (one, not in a list, for ``width`` 0).

    ``value`` is one command for every vehicle (``(width,)``, or a number for
    ``width`` 0), whose components are floats, or one per vehicle (``(n, width)``
    or ``(n,)``), whose components are ``(n,)`` arrays (floats for one vehicle).
    """
    if width == 0 and isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
        return float(value)
    arr = np.asarray(value, dtype=float)
    want = (width,) if width else ()
    shared = arr.shape == want
    if not shared and arr.shape != (n, *want):
        raise ValueError(f"{name} must have shape {want} or {(n, *want)}, got {arr.shape}")
    if shared or ops is SCALAR:
        values = arr.tolist() if arr.ndim == 1 else arr.reshape(-1).tolist()
        if not math.isfinite(sum(values)):
            check_finite(name, arr)
        return values if width else values[0]
    check_finite(name, arr)
    return list(arr.T) if width else arr
