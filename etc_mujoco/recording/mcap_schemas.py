"""The JSON Schemas of ``run.mcap``'s JSON topics (the public contract of docs/recordings.md).

Two layouts: *per follower* (N <= :data:`PACK_ABOVE`: ``/follower/<i>/state``, ``/follower/<i>/weights``,
``/disturbance/<i>``) and *packed* (N > :data:`PACK_ABOVE`: ``/followers/state``,
``/followers/weights``, ``/followers/disturbance``, every per-follower number an array whose element
``i - 1`` is follower ``i``). ``/leader`` and ``/events`` are the same in both. Every field has one
JSON type; a non-finite number (or an array holding one) is omitted and named in ``non_finite``.
"""

from __future__ import annotations

from typing import Any

from ..control.base import MODE_NAMES
from ..records import RunMeta

#: Version of the message contract of docs/recordings.md (metadata record ``recording``).
#: 1: numbers typed ``["number", "null"]``, null = non-finite; 2: one type per field, non-finite
#: numbers omitted and listed in ``non_finite``, ``/tf`` + ``/scene``, ``record_every``.
#: 3: above :data:`PACK_ABOVE` followers the *packed* layout (one message per recorded period and
#: quantity, arrays over the followers: ``/followers/state``, ``/followers/weights``,
#: ``/followers/disturbance``); metadata ``recording.layout``. The per-follower layout is that of 2.
CONTRACT_VERSION = "3"
#: Above this many followers both recorders write their *packed* layout (MCAP: arrays over the
#: followers in one message per recorded period; rerun: one entity per quantity with N instances).
PACK_ABOVE = 12
NON_FINITE_RULE = (
    "a non-finite number (NaN, +-inf) is omitted from its message and its field name is listed "
    "in the message's non_finite array (absent when every number is finite)"
)

_JSON_SCHEMA = "https://json-schema.org/draft/2020-12/schema"
_NUM: dict[str, Any] = {"type": "number"}
_NON_FINITE: dict[str, Any] = {
    "type": "array",
    "items": {"type": "string"},
    "description": "fields omitted because their value was non-finite (only present then)",
}


def _num(description: str) -> dict[str, Any]:
    return {**_NUM, "description": description}


def _object_schema(title: str, description: str, properties: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """A closed JSON Schema object. Required: ``t`` and every non-numeric field (a number may be
    omitted when non-finite, see :data:`NON_FINITE_RULE`); ``non_finite`` is allowed on every one."""
    required = [k for k, p in properties.items() if k == "t" or p["type"] not in ("number", "array")]
    return {
        "$schema": _JSON_SCHEMA,
        "title": title,
        "description": description,
        "type": "object",
        "properties": {**properties, "non_finite": _NON_FINITE},
        "required": required,
        "additionalProperties": False,
    }


def state_schema(order: int) -> dict[str, Any]:
    """JSON Schema of ``/follower/<i>/state`` for backstepping order ``order``."""
    return _object_schema(
        "etc_mujoco.FollowerState",
        "One follower at the start of a control period, after the controller ran.",
        {
            "t": _num("simulation time [s]"),
            "y": _num("joint position x_{i,1} [rad or m]"),
            "y_dot": _num("joint velocity x_{i,2} [rad/s or m/s]"),
            "y_ref": _num("leader position y_r [rad or m]"),
            "z": {
                "type": "array",
                "items": _NUM,
                "minItems": order,
                "maxItems": order,
                "description": "backstepping errors z_{i,1..n} (omitted if any is non-finite)",
            },
            "u_star": _num("optimal control u*_i, eq. (16)"),
            "kappa": _num("ETC candidate kappa_i, eqs. (18)/(19)"),
            "u": _num("held (applied) control u_i, eq. (17)"),
            "u_f": _num("low-pass filtered control"),
            "torque": _num("commanded generalized force [N m or N]"),
            "applied": _num("generalized force MuJoCo applied after clipping [N m or N]"),
            "saturated": {"type": "boolean", "description": "the actuator clipped the command"},
            "triggered": {"type": "boolean", "description": "an event fired this period"},
            "mode": {"type": "string", "enum": list(MODE_NAMES), "description": "trigger regime"},
        },
    )


def weights_schema(weight_names: tuple[str, ...]) -> dict[str, Any]:
    """JSON Schema of ``/follower/<i>/weights``: ``t`` plus one number per weight norm."""
    props = {"t": _num("simulation time [s]")}
    props.update({name: _num(f"weight norm {name}") for name in weight_names})
    return _object_schema("etc_mujoco.FollowerWeights", "Weight norms of one follower.", props)


LEADER_SCHEMA = _object_schema(
    "etc_mujoco.Leader",
    "The leader's broadcast y_r and its derivative.",
    {
        "t": _num("simulation time [s]"),
        "y_r": _num("leader position [rad or m]"),
        "y_r_dot": _num("leader velocity [rad/s or m/s]"),
    },
)

EVENT_SCHEMA = _object_schema(
    "etc_mujoco.Event",
    "One triggering event: the held control jumps from u_before to kappa.",
    {
        "t": _num("simulation time [s]"),
        "follower": {"type": "integer", "minimum": 1, "description": "1-based follower index"},
        "mode": {"type": "string", "enum": list(MODE_NAMES), "description": "trigger regime"},
        "kappa": _num("ETC candidate kappa_i, the new held control"),
        "u_before": _num("held control before the event (0 before the first period)"),
        "pi": _num("measurement error pi_i = kappa_i - u_before"),
    },
)

DISTURBANCE_SCHEMA = _object_schema(
    "etc_mujoco.Disturbance",
    "Torques injected on one joint, averaged over the control period's physics steps.",
    {
        "t": _num("simulation time [s]"),
        "deterministic": _num("deterministic disturbance f [N m or N]"),
        "fault": _num("actuator fault c xi [N m or N]"),
        "noise": _num("Wiener noise [N m or N]"),
    },
)

DISTURBANCE_KEYS = ("deterministic", "fault", "noise")


def packed(meta: RunMeta) -> bool:
    """Whether a run is recorded in the packed layout (more than :data:`PACK_ABOVE` followers)."""
    return meta.n_followers > PACK_ABOVE


def _array(items: dict[str, Any], n: int, description: str) -> dict[str, Any]:
    return {"type": "array", "items": items, "minItems": n, "maxItems": n, "description": description}


def packed_state_schema(n: int, order: int) -> dict[str, Any]:
    """``/followers/state``: the fields of ``/follower/<i>/state`` as arrays over the N followers
    (element ``i - 1`` is follower ``i``); ``z`` becomes ``z_1 .. z_order``, each an N-array."""
    per = {k: v for k, v in state_schema(order)["properties"].items() if k not in ("t", "y_ref", "non_finite")}
    props: dict[str, dict[str, Any]] = {
        "t": _num("simulation time [s]"),
        "y_ref": _num("leader position y_r [rad or m]"),
    }
    for key, p in per.items():
        if key == "z":
            for j in range(1, order + 1):
                props[f"z_{j}"] = _array(_NUM, n, f"backstepping error z_{{i,{j}}} of every follower")
            continue
        items = {k: v for k, v in p.items() if k != "description"}
        props[key] = _array(items, n, f"{p['description']}, of every follower")
    schema = _object_schema(
        "etc_mujoco.FollowersState", "Every follower at the start of a control period (packed layout).", props
    )
    schema["required"] = ["t", "saturated", "triggered", "mode"]
    return schema


def packed_schema(title: str, description: str, keys: tuple[str, ...], what: str, n: int) -> dict[str, Any]:
    """A packed topic of numbers only: ``t`` plus one N-array per key."""
    props = {"t": _num("simulation time [s]")}
    props.update({k: _array(_NUM, n, f"{what} {k} of every follower") for k in keys})
    return _object_schema(title, description, props)
