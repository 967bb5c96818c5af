"""StepRecords as rows of float64 numbers, for the recorder process (:mod:`etc_mujoco.recording.process`).

A :class:`Flattener` is made from the first :class:`~etc_mujoco.records.StepRecord` of a run: it
walks the record's dataclasses (``StepRecord``, ``Observation``, ``ControlOutput``) and notes the
attribute path of every leaf — an array, a number, ``None``, a dict of arrays. Per period
:meth:`Flattener.split` reads all leaves in one call and returns the record's *key* (the shapes and
dtypes of its arrays, the types of its numbers, its dict keys, its other values), its numbers and
its arrays. A :class:`RowLayout` exists per key (the loop's records have two: with and without the
geoms' poses, ``StepRecord.geom_xpos``): :meth:`RowLayout.pack` copies a record into one row (its
numbers, then one ``np.concatenate`` of its arrays), :meth:`RowLayout.unpack` builds it back — the
same classes, the same dict keys in the same order, every array with its shape and dtype, every
number with its type.

A float64 holds every value of a float64, bool, int8…int32 or uint8…uint32 array exactly; a record
with any other leaf (an int64 array, an object that is not hashable, …) has no layout
(:class:`Unpackable`) and the recorder process gets it pickled instead.
"""

from __future__ import annotations

import dataclasses
import itertools
import operator
from typing import Any, Callable

import numpy as np

from ..records import StepRecord

__all__ = ["Flattener", "RowLayout", "Unpackable"]

#: Array dtypes whose every value a float64 holds exactly: kind -> largest itemsize.
EXACT_KINDS = {"f": 8, "b": 1, "i": 4, "u": 4}
#: Leaf types carried as numbers (restored with their type); anything else is a constant of the layout.
_NUMBER_TYPES = (
    float,
    np.float64,
    np.float32,
    np.float16,
    np.bool_,
    np.int8,
    np.int16,
    np.int32,
    np.uint8,
    np.uint16,
    np.uint32,
)


class Unpackable(ValueError):
    """A record holds a leaf a float64 row cannot carry exactly (the record is sent pickled)."""


def _tree(obj: Any, path: str, paths: list[str]) -> Any:
    """The dataclass skeleton of ``obj``: ``("obj", cls, ((field, subtree), ...))`` or ``("leaf", slot)``
    (``slot``: index into ``paths``, where the leaf's attribute path is appended)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        if not all(f.init for f in dataclasses.fields(obj)):
            raise Unpackable(f"{type(obj).__name__} has a field its __init__ does not take")
        fields = tuple(
            (f.name, _tree(getattr(obj, f.name), f"{path}{f.name}.", paths)) for f in dataclasses.fields(obj)
        )
        return ("obj", type(obj), fields)
    paths.append(path[:-1])
    return ("leaf", len(paths) - 1)


_SHAPE = operator.attrgetter("shape")
_DTYPE = operator.attrgetter("dtype")


def _items(idx: list[int]) -> Callable[[tuple[Any, ...]], tuple[Any, ...]]:
    """``values -> tuple(values[i] for i in idx)`` in one C call."""
    if not idx:
        return lambda values: ()
    if len(idx) == 1:
        i = idx[0]
        return lambda values: (values[i],)
    return operator.itemgetter(*idx)


class Flattener:
    """Reads the leaves of records shaped like ``sample`` (the parent's side; see the module docstring)."""

    def __init__(self, sample: StepRecord) -> None:
        paths: list[str] = []
        self.tree = _tree(sample, "", paths)
        self.n_leaves = len(paths)
        get = operator.attrgetter(*paths)
        self._get: Callable[[StepRecord], tuple[Any, ...]] = get if len(paths) > 1 else (lambda r: (get(r),))
        self._plans: dict[tuple[type, ...], tuple[Any, ...]] = {}

    def _plan(self, types: tuple[type, ...]) -> tuple[Any, ...]:
        """Which leaves are numbers, arrays, dicts (of arrays) and other values, for leaves of ``types``."""
        kinds: dict[str, list[int]] = {"n": [], "a": [], "d": [], "v": []}
        for i, tp in enumerate(types):
            kind = "a" if tp is np.ndarray else "n" if tp in _NUMBER_TYPES else "d" if tp is dict else "v"
            kinds[kind].append(i)
        plan = (
            kinds["n"],
            kinds["a"],
            kinds["d"],
            kinds["v"],
            _items(kinds["n"]),
            _items(kinds["a"]),
            _items(kinds["v"]),
        )
        self._plans[types] = plan
        return plan

    def split(self, rec: StepRecord) -> tuple[tuple[Any, ...], tuple[Any, ...], list[np.ndarray]]:
        """``(key, numbers, arrays)`` of ``rec``: its leaves read in one call.

        The key holds the leaves' types, the dicts' keys, the arrays' types, shapes and dtypes and
        the other leaves' values (``None``, a string, ...: hashable, or the layout lookup raises
        ``TypeError``). The arrays are the array leaves, then the dicts' values, in order."""
        try:
            values = self._get(rec)
        except AttributeError as e:  # a field that held a dataclass holds something else now
            raise Unpackable(str(e)) from None
        types = tuple(map(type, values))
        plan = self._plans.get(types) or self._plan(types)
        arrays = list(plan[5](values))
        keys = []
        for i in plan[2]:
            d = values[i]
            keys.append(tuple(d))
            arrays.extend(d.values())
        key = (
            types,
            tuple(keys),
            tuple(map(type, arrays)),
            tuple(map(_SHAPE, arrays)),
            tuple(map(_DTYPE, arrays)),
            plan[6](values),
        )
        return key, plan[4](values), arrays

    def layout(self, key: tuple[Any, ...]) -> RowLayout:
        """The layout of the records of ``key`` (from :meth:`split`); :class:`Unpackable` if none fits."""
        types, keys, atypes, shapes, dtypes, consts = key
        if any(tp is not np.ndarray for tp in atypes):
            raise Unpackable("a dict whose values are not all arrays")
        num, arr, dct, val = self._plans[types][:4]
        return RowLayout(
            self.tree,
            self.n_leaves,
            (num, [types[i] for i in num]),
            arr,
            list(zip(dct, keys)),
            shapes,
            dtypes,
            list(zip(val, consts)),
        )


class RowLayout:
    """How the records of one key map to a float64 row, and back (picklable: it goes to the child).

    Attributes:
        size: floats per row.
    """

    def __init__(
        self,
        tree: Any,
        n_leaves: int,
        numbers: tuple[list[int], list[type]],
        arrays: list[int],
        dicts: list[tuple[int, tuple[str, ...]]],
        shapes: tuple[tuple[int, ...], ...],
        dtypes: tuple[np.dtype, ...],
        consts: list[tuple[int, Any]],
    ) -> None:
        self.tree, self.n_leaves = tree, n_leaves
        self.numbers = list(zip(*numbers, strict=True))  # (leaf, type)
        self.n_numbers = len(self.numbers)
        self.arrays, self.dicts, self.consts = arrays, dicts, consts
        self.spans: list[tuple[int, int, tuple[int, ...], np.dtype]] = []
        at = self.n_numbers
        for shape, dtype in zip(shapes, dtypes, strict=True):
            if dtype.itemsize > EXACT_KINDS.get(dtype.kind, 0):
                raise Unpackable(f"an array of dtype {dtype} does not fit a float64 row exactly")
            size = int(np.prod(shape, dtype=np.int64))
            self.spans.append((at, at + size, shape, dtype))
            at += size
        self.size = at

    def pack(self, numbers: tuple[Any, ...], arrays: list[np.ndarray], row: np.ndarray) -> None:
        """Copy a record's numbers and arrays (from :meth:`Flattener.split`) into ``row`` (``size`` floats)."""
        n = self.n_numbers
        if n:
            row[:n] = numbers
        if arrays:
            np.concatenate(arrays, axis=None, out=row[n : self.size], casting="safe")

    def unpack(self, rows: np.ndarray) -> list[StepRecord]:
        """The records of ``rows`` (``(R, size)``; float64 arrays are views of it, the others copies).

        Column by column: per leaf, the values of all R records (numbers converted back to their
        type, arrays as row views of one ``(R, *shape)`` array), then one constructor call per
        dataclass and record."""
        count = len(rows)
        columns = []
        for a, b, shape, dtype in self.spans:
            col = rows[:, a:b].reshape((count, *shape))
            columns.append(col if dtype == np.float64 else col.astype(dtype))
        leaves: list[Any] = [None] * self.n_leaves
        for j, (i, tp) in enumerate(self.numbers):
            leaves[i] = list(map(tp, rows[:, j].tolist()))
        for i, col in zip(self.arrays, columns, strict=False):
            leaves[i] = col  # iterating an (R, ...) array gives its rows: views
        at = len(self.arrays)
        for i, keys in self.dicts:
            if keys:
                leaves[i] = [dict(zip(keys, v, strict=True)) for v in zip(*columns[at : at + len(keys)], strict=True)]
            else:  # an empty dict (e.g. a PD controller's weights): one per record, not zip() of nothing
                leaves[i] = [{} for _ in range(count)]
            at += len(keys)
        for i, v in self.consts:
            leaves[i] = itertools.repeat(v, count)
        build = self._builder()
        records = [build(values) for values in zip(*leaves)]
        if len(records) != count:  # a leaf kind that gave too few values must never drop records silently
            raise RuntimeError(f"unpacked {len(records)} records from {count} rows")
        return records

    def _builder(self) -> Callable[[tuple[Any, ...]], StepRecord]:
        builder = getattr(self, "_build", None)
        if builder is None:
            builder = self._build = _builder(self.tree)
        return builder

    def __getstate__(self) -> dict[str, Any]:  # the compiled builder is made again where it is used
        return {k: v for k, v in self.__dict__.items() if k != "_build"}


def _builder(node: Any) -> Callable[[tuple[Any, ...]], Any]:
    """``values -> the object of node``: a dataclass from its fields' values — positionally (runs of
    leaves as slices of ``values``), by keyword when it has keyword-only fields."""
    if node[0] == "leaf":
        return operator.itemgetter(node[1])
    _, cls, fields = node
    if any(f.kw_only for f in dataclasses.fields(cls)):
        names, subs = [name for name, _ in fields], [_builder(sub) for _, sub in fields]
        return lambda values: cls(**{name: sub(values) for name, sub in zip(names, subs, strict=True)})
    parts: list[tuple[int, int] | Callable[[tuple[Any, ...]], Any]] = []
    for _, sub in fields:  # leaves are numbered depth first: a run of leaf fields is one slice
        if sub[0] == "leaf" and parts and isinstance(parts[-1], tuple) and parts[-1][1] == sub[1]:
            parts[-1] = (parts[-1][0], sub[1] + 1)
        else:
            parts.append((sub[1], sub[1] + 1) if sub[0] == "leaf" else _builder(sub))
    if len(parts) == 1 and isinstance(parts[0], tuple):
        a, b = parts[0]
        return lambda values: cls(*values[a:b])

    def build(values: tuple[Any, ...]) -> Any:
        args: list[Any] = []
        for part in parts:
            if isinstance(part, tuple):
                args.extend(values[part[0] : part[1]])
            else:
                args.append(part(values))
        return cls(*args)

    return build
