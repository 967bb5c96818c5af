"""The JSON text of ``run.mcap``'s per-period messages, a whole period at a time.

The recorder hands over one period as a ``(parts, N)`` float block (rows: y, y_dot, z_1..z_order,
u_star, kappa, u, u_f, torque, applied, the weights, the three disturbances, u_before — see
:func:`block_rows`) plus the booleans and trigger modes. Encoding it costs a fixed number of
C-level calls per period, whatever N:

* per-follower layout (:class:`PeriodEncoder`): every number of the period is formatted by one
  ``orjson.dumps`` of a numpy vector, cut into tokens and poured into one ``%``-template of all
  the period's messages. The text equals compact ``json.dumps`` (Python's ``repr`` of each float:
  the shortest decimal that reads back to the same double) byte for byte: orjson writes the same
  digits and only spells exponents differently (``1e-7`` for ``1e-07``, ``0.00001`` for
  ``1e-05``), so the rare numbers below 1e-4 or from 1e16 on are re-formatted with ``repr``.
* packed layout (:class:`PackedEncoder`, N > 12): one message per quantity with N-arrays,
  ``orjson.dumps`` of a dict of numpy arrays (orjson's own number spelling, equally exact).

A period holding a non-finite number takes the slow path (:func:`finite_only`, dicts through
``json``): such numbers are omitted and named in the message's ``non_finite`` list.
"""

from __future__ import annotations

import json
import math
import re
from typing import Any

import numpy as np
import orjson

from ..control.base import MODE_NAMES
from .mcap_schemas import DISTURBANCE_KEYS

_OPT = orjson.OPT_SERIALIZE_NUMPY
_encode = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode
_MODES = np.array(MODE_NAMES, dtype=object)
# orjson's spellings that differ from repr's, respelled on the whole text of a period's numbers.
# The first two replacements are literal (C only, whatever the number of matches).
_EXP_POSITIVE = re.compile(rb"e(?=\d)")  # orjson's 1e16 → repr's 1e+16
_EXP_1DIGIT = re.compile(rb"e-(?=\d[,\]])")  # orjson's 1e-7 → repr's 1e-07
_FIXED_SMALL = re.compile(rb"0\.0000\d+")  # orjson's 0.000015 → repr's 1.5e-05 (a literal start: fast)
_EVENT_T = '{"t":%r,"follower":%d,"mode":"%s","kappa":%r,"u_before":%r,"pi":%r}'


def to_ns(t: float) -> int:
    """Simulation time [s] → integer nanoseconds, ``round(t · 1e9)``."""
    return round(t * 1e9)


def block_rows(n_z: int, n_w: int) -> dict[str, int]:
    """Row offsets in the per-period block: ``y``, ``y_dot``, ``z`` (first of ``n_z``), ``u_star``
    (then kappa, u, u_f, torque, applied), ``w`` (first weight), ``d`` (first disturbance), ``u_before``."""
    st = 2 + n_z
    return {"y": 0, "y_dot": 1, "z": 2, "u_star": st, "w": st + 6, "d": st + 6 + n_w, "u_before": st + 9 + n_w}


_STATE_NUMS = ("u_star", "kappa", "u", "u_f", "torque", "applied")


def finite_only(obj: dict[str, Any]) -> bytes:
    """Compact JSON of ``obj`` without its non-finite numbers (a list or array with one is dropped
    whole); their names go to ``non_finite``."""
    out: dict[str, Any] = {}
    dropped: list[str] = []
    for k, v in obj.items():
        if isinstance(v, np.ndarray):
            v = v.tolist()
        if (isinstance(v, float) and not math.isfinite(v)) or (
            isinstance(v, list) and not all(not isinstance(x, float) or math.isfinite(x) for x in v)
        ):
            dropped.append(k)
        else:
            out[k] = v
    if dropped:
        out["non_finite"] = dropped
    return _encode(out).encode()


def _respell(m: re.Match[bytes]) -> bytes:
    """``repr`` of a matched number in [1e-5, 1e-4) (its sign stays in front); a match that is
    the inside of a number (``10.00001``) unchanged."""
    if m.string[m.start() - 1] in b",[-":
        return repr(float(m[0])).encode()
    return m[0]


def number_text(vals: np.ndarray) -> bytes:
    """The JSON array text of ``vals`` through one ``orjson.dumps``, every finite float spelled as
    its ``repr`` (a non-finite one is ``null``).

    orjson writes the same shortest digits as ``repr`` but spells exponents its own way: ``1e16``
    and ``1e-7`` (repr: ``1e+16``, ``1e-07``), fixed by two literal replacements on the whole text,
    and ``0.00001`` for numbers in [1e-5, 1e-4) (repr: ``1e-05``), re-formatted with ``repr``
    (tests/test_recording.py::test_number_tokens_spell_every_double_as_repr).
    """
    raw = orjson.dumps(vals, option=_OPT)
    if b"e" in raw:
        raw = _EXP_POSITIVE.sub(b"e+", _EXP_1DIGIT.sub(b"e-0", raw))
    if b"0.0000" in raw:  # a number in [1e-5, 1e-4) written without exponent
        raw = _FIXED_SMALL.sub(_respell, raw)
    return raw


def number_tokens(vals: np.ndarray) -> list[bytes]:
    """``repr`` of every float of ``vals`` (finite), as bytes (:func:`number_text`, split)."""
    return number_text(vals)[1:-1].split(b",")


def leader_message(t: float, y_r: float, y_r_dot: float) -> bytes:
    """The ``/leader`` message (for the packed layout; the per-follower template has its own)."""
    if math.isfinite(t) and math.isfinite(y_r) and math.isfinite(y_r_dot):
        return b'{"t":%s,"y_r":%s,"y_r_dot":%s}' % tuple(repr(v).encode() for v in (t, y_r, y_r_dot))
    return finite_only({"t": t, "y_r": y_r, "y_r_dot": y_r_dot})


def event_message(t: float, i: int, mode: str, kappa: float, u_before: float) -> bytes:
    """One ``/events`` message (``i`` 0-based)."""
    if math.isfinite(kappa) and math.isfinite(u_before):
        return (_EVENT_T % (t, i + 1, mode, kappa, u_before, kappa - u_before)).encode()
    event = {"t": t, "follower": i + 1, "mode": mode, "kappa": kappa, "u_before": u_before, "pi": kappa - u_before}
    return finite_only(event)


class PeriodEncoder:
    """All messages of one period in the per-follower layout: per follower ``state``, ``weights``,
    ``disturbance``, then ``/leader`` (the order of :attr:`McapRecorder` channels).

    Built once per (N, order, weights): a bytes ``%``-template of the whole period whose ``%s``
    slots take, in order, the tokens of one :func:`number_text` of the numbers gathered from
    ``[t, y_r, y_r_dot, *block.ravel()]`` in slot order — except each follower's flags slot
    (``"saturated":%s``), which takes ``false,"triggered":true,"mode":"static"`` from a table; its
    gathered number is a placeholder. Messages are ``\\n``-separated (compact JSON has none).
    """

    def __init__(self, n: int, n_z: int, weight_names: tuple[str, ...]) -> None:
        self.n, self.n_z = n, n_z
        self.weight_names = weight_names
        r = block_rows(n_z, len(weight_names))
        slots: list[int] = []  # per slot: index into src, or -1 - i for follower i's flags
        messages: list[str] = []

        def b(row: int, i: int) -> int:
            return 3 + row * n + i

        def message(fields: list[tuple[str, Any]]) -> str:
            parts = []
            for key, slot in fields:
                k = json.dumps(key).replace("%", "%%") + ":"
                if isinstance(slot, list):
                    slots.extend(slot)
                    parts.append(k + "[" + ",".join("%s" for _ in slot) + "]")
                else:
                    slots.append(slot)
                    parts.append(k + "%s")
            return "{" + ",".join(parts) + "}"

        for i in range(n):
            state: list[tuple[str, Any]] = [("t", 0), ("y", b(r["y"], i)), ("y_dot", b(r["y_dot"], i)), ("y_ref", 1)]
            state.append(("z", [b(r["z"] + j, i) for j in range(n_z)]))
            state += [(k, b(r["u_star"] + j, i)) for j, k in enumerate(_STATE_NUMS)]
            state.append(("saturated", -1 - i))  # then "triggered" and "mode": the flags token
            messages.append(message(state))
            messages.append(message([("t", 0), *((w, b(r["w"] + j, i)) for j, w in enumerate(weight_names))]))
            messages.append(message([("t", 0), *((d, b(r["d"] + j, i)) for j, d in enumerate(DISTURBANCE_KEYS))]))
        messages.append(message([("t", 0), ("y_r", 1), ("y_r_dot", 2)]))
        self.template = "\n".join(messages).encode()
        #: the flags slot of each follower, in follower order
        self.flag_at = [j for i in range(n) for j, s in enumerate(slots) if s == -1 - i]
        self.gather = np.array([max(s, 0) for s in slots], dtype=np.intp)
        # every number but u_before (the last row) is written: a non-finite one shows as null
        assert {s for s in slots if s >= 0} == set(range(3 + r["u_before"] * n))
        bools = (b"false", b"true")
        #: flags[saturated][triggered][mode]: the rest of the state message after "saturated":
        self.flags = [
            [[b'%s,"triggered":%s,"mode":%s' % (s, tr, json.dumps(m).encode()) for m in MODE_NAMES] for tr in bools]
            for s in bools
        ]

    def encode(self, src: np.ndarray, saturated: list, triggered: list, modes: list) -> list[bytes] | None:
        """The 3 N + 1 messages of a period, ``src = [t, y_r, y_r_dot, *block.ravel()]``, the flags
        as lists (bool, bool, mode index); ``None`` if a written number is not finite (then
        :meth:`encode_non_finite`)."""
        raw = number_text(src[self.gather])
        if b"null" in raw:
            return None
        toks = raw[1:-1].split(b",")
        flags = self.flags
        for j, s, tr, m in zip(self.flag_at, saturated, triggered, modes):
            toks[j] = flags[s][tr][m]
        return (self.template % tuple(toks)).split(b"\n")

    def encode_non_finite(
        self, t: float, y_r: float, y_r_dot: float, block: np.ndarray, saturated: list, triggered: list, modes: list
    ) -> list[bytes]:
        """The same messages when some number is non-finite (omitted, named in ``non_finite``)."""
        r = block_rows(self.n_z, len(self.weight_names))
        rows = block.T.tolist()
        st, w, d = r["u_star"], r["w"], r["d"]
        out = []
        for i, row in enumerate(rows):
            state = {"t": t, "y": row[0], "y_dot": row[1], "y_ref": y_r, "z": row[2:st]}
            state.update(zip(_STATE_NUMS, row[st : st + 6]))
            state.update(saturated=saturated[i], triggered=triggered[i], mode=modes[i])
            out.append(finite_only(state))
            out.append(finite_only({"t": t, **dict(zip(self.weight_names, row[w:d]))}))
            out.append(finite_only({"t": t, **dict(zip(DISTURBANCE_KEYS, row[d : d + 3]))}))
        out.append(finite_only({"t": t, "y_r": y_r, "y_r_dot": y_r_dot}))
        return out


class PackedEncoder:
    """The three messages of one period in the packed layout (``/followers/state``,
    ``/followers/weights``, ``/followers/disturbance``) — ``/leader`` is the per-follower one."""

    def __init__(self, n: int, n_z: int, weight_names: tuple[str, ...]) -> None:
        self.n, self.n_z = n, n_z
        self.weight_names = weight_names
        self.rows = block_rows(n_z, len(weight_names))

    def encode(
        self, t: float, y_r: float, block: np.ndarray, saturated: np.ndarray, triggered: np.ndarray, modes: np.ndarray
    ) -> list[bytes]:
        r = self.rows
        st, w, d = r["u_star"], r["w"], r["d"]
        state: dict[str, Any] = {"t": t, "y_ref": y_r, "y": block[0], "y_dot": block[1]}
        state.update((f"z_{j + 1}", block[2 + j]) for j in range(self.n_z))
        state.update((k, block[st + j]) for j, k in enumerate(_STATE_NUMS))
        state.update(saturated=saturated, triggered=triggered, mode=_MODES[modes].tolist())
        weights: dict[str, Any] = {"t": t, **{k: block[w + j] for j, k in enumerate(self.weight_names)}}
        dist: dict[str, Any] = {"t": t, **{k: block[d + j] for j, k in enumerate(DISTURBANCE_KEYS)}}
        if np.isfinite(block[: r["u_before"]]).all() and math.isfinite(t + y_r):
            return [orjson.dumps(m, option=_OPT) for m in (state, weights, dist)]
        return [finite_only(m) for m in (state, weights, dist)]
