"""The few operations a model step spells differently for a float and for an array of variants.

Each model's step is written once, in plain Python arithmetic. Run on floats it is the single
run (a node, ``eps-sim batch``); run on numpy arrays holding one value per variant it is many
variants at once (eps_sim.batch.variants, which builds such an *array* copy of a model). Python's
operators and ``abs`` mean the same for both; what does not (``x if c else y``, ``math.cos``,
``bisect``, ``seq[j]`` with one index per variant) goes through the model's ``_ops``:
:data:`SCALAR` on a model as built, :data:`ARRAY` on its array copy. The scalar forms are what the
code wrote before (the same floats, bit for bit); the array forms are their numpy equivalents.
"""
from __future__ import annotations

import math
import types
from bisect import bisect_right
from typing import Any, Callable, Sequence

import numpy as np


class _Operations:
    """A namespace of operations: each instance holds them in its own dict (an attribute lookup on
    the hot path then finds the function at once, not through the class's staticmethod)."""

    def __init__(self) -> None:
        for name in dir(type(self)):
            if not name.startswith("_"):
                self.__dict__[name] = getattr(type(self), name)


class ScalarOps(_Operations):
    """Floats: the plain-Python forms."""

    cos = staticmethod(math.cos)
    sin = staticmethod(math.sin)
    tan = staticmethod(math.tan)
    tanh = staticmethod(math.tanh)
    atan = staticmethod(math.atan)
    sqrt = staticmethod(math.sqrt)
    atan2 = staticmethod(math.atan2)

    @staticmethod
    def where(condition: Any, if_true: Any, if_false: Any) -> Any:
        """``if_true if condition else if_false`` (both already evaluated)."""
        return if_true if condition else if_false

    @staticmethod
    def clip(value: Any, low: Any, high: Any) -> Any:
        """``value`` held to [low, high]; NaN stays NaN."""
        return low if value < low else (high if value > high else value)

    @staticmethod
    def sign(value: Any) -> Any:
        """1.0, -1.0 or 0.0 as ``value`` is positive, negative or neither (0 or NaN)."""
        return 1.0 if value > 0.0 else (-1.0 if value < 0.0 else 0.0)

    @staticmethod
    def quotient_or_zero(numerator: Any, denominator: Any) -> Any:
        """``numerator / denominator``, 0 where the denominator is 0 (a tyre's B = K / (C D) at D = 0)."""
        return numerator / denominator if denominator != 0.0 else 0.0

    @staticmethod
    def changed(value: Any, kept: Any) -> bool:
        """Whether ``value`` differs from the ``kept`` one a cache is for (NaN always differs)."""
        return value != kept

    @staticmethod
    def segment(breakpoints: Sequence[float], value: Any) -> Any:
        """Index j of the interval [b_j, b_j+1) of ascending ``breakpoints`` holding ``value``,
        clamped to 0 .. len - 2 (``bisect_right(breakpoints, value) - 1``, clamped)."""
        j = bisect_right(breakpoints, value) - 1
        last = len(breakpoints) - 2
        return 0 if j < 0 else (last if j > last else j)

    @staticmethod
    def take(values: Sequence[Any], index: Any) -> Any:
        """``values[index]``."""
        return values[index]

    @staticmethod
    def blend(table: Sequence[Sequence[float]], low: Any, high: Any, weight: Any) -> Any:
        """Row ``low`` of ``table`` plus ``weight`` times (row ``high`` - row ``low``), entry by entry."""
        return tuple(a + weight * (b - a) for a, b in zip(table[low], table[high]))


#: numpy forms of the tuples the array operations take (tables shared by every variant stay tuples
#: in the array copy): converted once, not at every step. Keyed by the tuple itself (equal tuples
#: are the same table), bounded.
_ARRAYS_OF_TUPLES: dict[tuple, np.ndarray] = {}
_RANGES: dict[int, np.ndarray] = {}


def _as_array(values: Any) -> np.ndarray:
    if type(values) is not tuple:
        return np.asarray(values)
    try:
        array = _ARRAYS_OF_TUPLES.get(values)
    except TypeError:       # a tuple holding arrays: not hashable, nor a shared table
        return np.asarray(values)
    if array is None:
        if len(_ARRAYS_OF_TUPLES) >= 256:
            _ARRAYS_OF_TUPLES.clear()
        array = _ARRAYS_OF_TUPLES[values] = np.array(values)
        array.flags.writeable = False
    return array


def _variant_range(count: int) -> np.ndarray:
    """0 .. count - 1 (the variant axis' indices), made once per count."""
    indices = _RANGES.get(count)
    if indices is None:
        indices = _RANGES[count] = np.arange(count)
        indices.flags.writeable = False
    return indices


class ArrayOps(_Operations):
    """numpy arrays over variants (a shared value may stay a float)."""

    cos = staticmethod(np.cos)
    sin = staticmethod(np.sin)
    tan = staticmethod(np.tan)
    tanh = staticmethod(np.tanh)
    atan = staticmethod(np.arctan)
    sqrt = staticmethod(np.sqrt)
    atan2 = staticmethod(np.arctan2)
    where = staticmethod(np.where)

    @staticmethod
    def clip(value: Any, low: Any, high: Any) -> Any:
        # np.minimum / np.maximum propagate NaN, as the scalar form does
        return np.minimum(np.maximum(value, low), high)

    @staticmethod
    def sign(value: Any) -> Any:
        return np.where(value > 0.0, 1.0, np.where(value < 0.0, -1.0, 0.0))   # (np.sign keeps NaN)

    @staticmethod
    def quotient_or_zero(numerator: Any, denominator: Any) -> Any:
        nonzero = np.not_equal(denominator, 0.0)
        return np.where(nonzero, numerator / np.where(nonzero, denominator, 1.0), 0.0)

    @staticmethod
    def changed(value: Any, kept: Any) -> bool:
        return bool(np.not_equal(value, kept).any())   # the ufunc and the method: np.any's wrapper cost ~6 us

    @staticmethod
    def segment(breakpoints: Any, value: Any) -> Any:
        """As the scalar form, for ``breakpoints`` (n,) shared or (n, variants): the count of
        breakpoints <= value, less one, clamped (shared: ``searchsorted``, which is bisect_right,
        NaN included; per variant: NaN gives 0, where bisect gives n - 2: the value computed from
        it is NaN either way)."""
        breakpoints = _as_array(breakpoints)
        if breakpoints.ndim == 1:
            count = breakpoints.searchsorted(value, side="right")
        else:
            count = np.sum(breakpoints <= value, axis=0)
        return np.minimum(np.maximum(count - 1, 0), len(breakpoints) - 2)

    @staticmethod
    def take(values: Any, index: Any) -> Any:
        """``values[index]`` per variant: ``values`` is (n,) (shared) or (n, variants) (one column
        per variant), ``index`` one int or one per variant."""
        values = _as_array(values)
        if values.ndim == 1:
            return values[index]
        return values[index, _variant_range(values.shape[-1])]

    @staticmethod
    def blend(table: Any, low: Any, high: Any, weight: Any) -> Any:
        """As the scalar form, one row per variant: ``table`` (rows, columns) shared or (rows,
        columns, variants), ``low``/``high``/``weight`` one per variant; (columns, variants)."""
        table = np.asarray(table)
        if np.ndim(low) == 0 and np.ndim(high) == 0:       # one row for all: (columns,) or (columns, variants)
            first, second = table[low], table[high]
        elif table.ndim == 2:
            first, second = table[low].T, table[high].T    # (columns, variants)
        else:
            variants = np.arange(table.shape[-1])
            first, second = table[low, :, variants].T, table[high, :, variants].T
        return first + weight * (second - first)


class Dual:
    """A number and its derivative along one direction (forward-mode differentiation): a model
    evaluated on Duals gives its exact first derivatives, e.g. the linear model of straight
    running from the nonlinear one (:func:`jacobian`). Comparisons use the value."""

    __slots__ = ("value", "slope")
    #: numpy defers to the Dual's operators (an array times a Dual is a Dual of arrays, not an array of Duals)
    __array_ufunc__ = None

    def __init__(self, value: float, slope: float = 0.0) -> None:
        self.value = value
        self.slope = slope

    @staticmethod
    def _of(other: Any) -> "Dual":
        return other if isinstance(other, Dual) else Dual(other)

    def __add__(self, other: Any) -> "Dual":
        o = Dual._of(other)
        return Dual(self.value + o.value, self.slope + o.slope)

    __radd__ = __add__

    def __sub__(self, other: Any) -> "Dual":
        o = Dual._of(other)
        return Dual(self.value - o.value, self.slope - o.slope)

    def __rsub__(self, other: Any) -> "Dual":
        return Dual._of(other) - self

    def __mul__(self, other: Any) -> "Dual":
        o = Dual._of(other)
        return Dual(self.value * o.value, self.slope * o.value + self.value * o.slope)

    __rmul__ = __mul__

    def __truediv__(self, other: Any) -> "Dual":
        o = Dual._of(other)
        return Dual(self.value / o.value, (self.slope * o.value - self.value * o.slope) / (o.value * o.value))

    def __rtruediv__(self, other: Any) -> "Dual":
        return Dual._of(other) / self

    def __neg__(self) -> "Dual":
        return Dual(-self.value, -self.slope)

    def __abs__(self) -> "Dual":
        return -self if self.value < 0.0 else self

    def __lt__(self, other: Any) -> bool:
        return self.value < Dual._of(other).value

    def __le__(self, other: Any) -> bool:
        return self.value <= Dual._of(other).value

    def __gt__(self, other: Any) -> bool:
        return self.value > Dual._of(other).value

    def __ge__(self, other: Any) -> bool:
        return self.value >= Dual._of(other).value


class DualOps(ScalarOps):
    """Duals (:class:`Dual`): the scalar forms, with the derivative carried along. ``functions``: the
    elementary functions of the values, math's (:data:`DUAL`: floats) or numpy's (:data:`ARRAY_DUAL`:
    values that are arrays over variants, e.g. the linearisations of many variants' bodies at once,
    eps_sim.batch.variants; the same floats, element by element)."""

    def __init__(self, functions: Any = math) -> None:
        super().__init__()
        self.__dict__.update(_dual_rules(functions))


def _dual_rules(f: Any) -> dict[str, Callable[..., Dual]]:
    """The derivative rules of the elementary functions, for the value functions of ``f``."""

    def cos(x: Any) -> Dual:
        x = Dual._of(x)
        return Dual(f.cos(x.value), -f.sin(x.value) * x.slope)

    def sin(x: Any) -> Dual:
        x = Dual._of(x)
        return Dual(f.sin(x.value), f.cos(x.value) * x.slope)

    def tan(x: Any) -> Dual:
        x = Dual._of(x)
        t = f.tan(x.value)
        return Dual(t, (1.0 + t * t) * x.slope)

    def tanh(x: Any) -> Dual:
        x = Dual._of(x)
        t = f.tanh(x.value)
        return Dual(t, (1.0 - t * t) * x.slope)

    def atan(x: Any) -> Dual:
        x = Dual._of(x)
        return Dual(f.atan(x.value), x.slope / (1.0 + x.value * x.value))

    def sqrt(x: Any) -> Dual:
        x = Dual._of(x)
        root = f.sqrt(x.value)
        return Dual(root, 0.5 * x.slope / root)

    def atan2(y: Any, x: Any) -> Dual:
        y, x = Dual._of(y), Dual._of(x)
        return Dual(f.atan2(y.value, x.value),
                    (x.value * y.slope - y.value * x.slope) / (x.value * x.value + y.value * y.value))

    return {"cos": cos, "sin": sin, "tan": tan, "tanh": tanh, "atan": atan, "sqrt": sqrt, "atan2": atan2}


#: numpy's functions under math's names (for :data:`ARRAY_DUAL`)
_NUMPY_FUNCTIONS = types.SimpleNamespace(cos=np.cos, sin=np.sin, tan=np.tan, tanh=np.tanh, atan=np.arctan,
                                         sqrt=np.sqrt, atan2=np.arctan2)


SCALAR = ScalarOps()
ARRAY = ArrayOps()
DUAL = DualOps()
ARRAY_DUAL = DualOps(_NUMPY_FUNCTIONS)


def jacobian(f: Callable[[Sequence[Any]], Sequence[Any]], point: Sequence[float]) -> np.ndarray:
    """d f_i / d z_j at ``point``, exactly (to rounding), of ``f(z)`` written with :data:`DUAL`'s
    operations: one evaluation per direction j. ``f`` written with :data:`ARRAY_DUAL`'s on constants
    that are arrays over variants: J[i, j, variant] (an entry all variants share is broadcast)."""
    slopes = []
    for j in range(len(point)):
        outputs = f([Dual(float(z), 1.0 if i == j else 0.0) for i, z in enumerate(point)])
        slopes += [y.slope if isinstance(y, Dual) else 0.0 for y in outputs]
    stacked = np.array(np.broadcast_arrays(*slopes), dtype=float)       # (directions * outputs, ...)
    return stacked.reshape((len(point), -1) + stacked.shape[1:]).swapaxes(0, 1)


__all__ = ["ARRAY", "ARRAY_DUAL", "DUAL", "SCALAR", "ArrayOps", "Dual", "DualOps", "ScalarOps", "jacobian"]
