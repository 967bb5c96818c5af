"""What ``rerun run.rrd`` opens on: the default blueprints (per follower, or packed above
:data:`~etc_mujoco.recording.mcap_schemas.PACK_ABOVE` followers), the geom archetypes and entity paths."""

from __future__ import annotations

from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ..records import GeomInfo, MeshData, RunMeta
from .mcap_schemas import PACK_ABOVE, packed
from .meshes import bounding_box, rerun_mesh

__all__ = [
    "PACK_ABOVE",
    "TIMELINE",
    "default_blueprint",
    "geom_entity",
    "geom_shape",
    "log_packed_styles",
    "log_series_styles",
    "packed",
]

TIMELINE = "sim_time"
Y_COLOR = (31, 119, 180)
REF_COLOR = (120, 120, 120)
U_COLOR = (44, 160, 44)
KAPPA_COLOR = (255, 127, 14)
EVENT_COLOR = (214, 39, 40)


def geom_entity(g: GeomInfo, index: int) -> str:
    """Entity path of a geom: ``/world/followers/<i>/<name>`` or ``/world/scene/<name>``.

    The geom name becomes one escaped path part (MuJoCo names like ``"f1/arm/link"`` contain
    slashes, which must not create nested transforms: every geom carries a *world* pose).
    """
    name = g.name or f"geom_{index}"
    part = rr.escape_entity_path_part(name)
    return f"/world/followers/{g.follower}/{part}" if g.follower > 0 else f"/world/scene/{part}"


def geom_shape(g: GeomInfo, mesh: tuple[MeshData, dict[int, Any] | None] | None = None) -> Any | None:
    """The rerun archetype drawing ``g`` in its local frame, or ``None`` for types not drawn.

    MuJoCo's capsule and cylinder are centred on the geom frame with the axis along local z
    (``size = (radius, half-length, -)``); rerun's capsule starts at its translation and extends
    along +z, hence the ``-half-length`` offset. A mesh (``mesh``: its triangles and a cache of
    vertex normals, or ``None`` for its bounding box) is in the geom frame as MuJoCo compiled it.
    """
    r, h, s3 = (float(v) for v in g.size)
    color = [int(round(255 * c)) for c in g.rgba]
    if g.type == "capsule":
        return rr.Capsules3D(lengths=[2 * h], radii=[r], translations=[(0.0, 0.0, -h)], colors=[color])
    if g.type == "cylinder":
        return rr.Cylinders3D(lengths=[2 * h], radii=[r], centers=[(0.0, 0.0, 0.0)], colors=[color])
    if g.type == "box":
        return rr.Boxes3D(half_sizes=[(r, h, s3)], colors=[color], fill_mode="solid")
    if g.type == "sphere":
        return rr.Ellipsoids3D(half_sizes=[(r, r, r)], colors=[color], fill_mode="solid")
    if g.type == "ellipsoid":
        return rr.Ellipsoids3D(half_sizes=[(r, h, s3)], colors=[color], fill_mode="solid")
    if g.type == "plane":
        # size = (x half-extent, y half-extent, grid spacing); 0 means infinite: draw 2 m × 2 m
        hx, hy = (r if r > 0 else 1.0), (h if h > 0 else 1.0)
        return rr.Boxes3D(half_sizes=[(hx, hy, 1e-3)], colors=[color], fill_mode="solid")
    if g.type == "mesh" and mesh is not None:
        data, normals = mesh
        if normals is not None:
            return rerun_mesh(data, g.rgba, normals)
        centre, half = bounding_box(data)
        return rr.Boxes3D(centers=[centre], half_sizes=[half], colors=[color], fill_mode="solid")
    return None  # unknown types (and a mesh without its data) are not drawn


def log_series_styles(rec: rr.RecordingStream, meta: RunMeta, types: list[str]) -> None:
    """Static series styles of the per-follower tree (``types``: each follower's joint type)."""
    for i in range(1, meta.n_followers + 1):
        o = f"/followers/{i}"
        unit = "rad" if types[i - 1] == "hinge" else "m"
        rec.log(f"{o}/y", rr.SeriesLines(names=f"y_{i} [{unit}]", colors=[Y_COLOR]), static=True)
        rec.log(f"{o}/y_ref", rr.SeriesLines(names=f"y_r [{unit}]", colors=[REF_COLOR]), static=True)
        rec.log(f"{o}/error", rr.SeriesLines(names=f"e_{i} = y_{i} - y_r [{unit}]"), static=True)
        rec.log(f"{o}/u", rr.SeriesLines(names=f"u_{i} (held)", colors=[U_COLOR]), static=True)
        rec.log(f"{o}/kappa", rr.SeriesLines(names=f"kappa_{i}", colors=[KAPPA_COLOR]), static=True)
        rec.log(
            f"{o}/events",
            rr.SeriesPoints(names="event", colors=[EVENT_COLOR], markers="circle", marker_sizes=3.0),
            static=True,
        )
        rec.log(
            f"{o}/inter_event",
            rr.SeriesPoints(names="inter-event interval [s]", markers="diamond", marker_sizes=2.0),
            static=True,
        )
        rec.log(f"{o}/K_u", rr.SeriesLines(names=f"K_u,{i}"), static=True)
        force = "N·m" if types[i - 1] == "hinge" else "N"
        rec.log(f"{o}/applied", rr.SeriesLines(names=f"applied [{force}]"), static=True)
        rec.log(f"{o}/saturated", rr.SeriesLines(names="saturated (1 = clipped)"), static=True)
        for name in meta.weight_names:
            rec.log(f"{o}/weights/{name}", rr.SeriesLines(names=name), static=True)


def log_packed_styles(rec: rr.RecordingStream, meta: RunMeta, types: list[str]) -> None:
    """Static series styles of the packed tree: one name per follower instance."""
    n = meta.n_followers
    unit = [("rad" if t == "hinge" else "m") for t in types]
    rec.log("/followers/y", rr.SeriesLines(names=[f"y_{i + 1} [{unit[i]}]" for i in range(n)]), static=True)
    rec.log("/followers/y_ref", rr.SeriesLines(names=f"y_r [{unit[0]}]", colors=[REF_COLOR], widths=2.0), static=True)
    for key, label in (
        ("error", "e_{}"),
        ("u", "u_{}"),
        ("kappa", "kappa_{}"),
        ("applied", "applied_{}"),
        ("saturated", "saturated_{}"),
    ):
        rec.log(f"/followers/{key}", rr.SeriesLines(names=[label.format(i + 1) for i in range(n)]), static=True)
    for name in meta.weight_names:
        rec.log(
            f"/followers/weights/{name}", rr.SeriesLines(names=[f"{name} ({i + 1})" for i in range(n)]), static=True
        )
    for i in range(1, n + 1):  # only the event series stay per follower (their instants differ)
        rec.log(
            f"/followers/{i}/events",
            rr.SeriesPoints(names=f"event {i}", colors=[EVENT_COLOR], markers="circle", marker_sizes=3.0),
            static=True,
        )


def _eye(meta: RunMeta) -> rrb.EyeControls3D | None:
    """A camera in front of the row of followers (the arms swing in the x–z plane), seeing them all."""
    pivots = meta.extra.get("pivots")
    if not pivots:
        return None
    p = np.asarray(pivots, dtype=float).reshape(-1, 3)
    lo, hi = p.min(axis=0), p.max(axis=0)
    reach = float(np.max(np.asarray(meta.extra.get("arm_length", 1.0), dtype=float)))
    centre = 0.5 * (lo + hi) - np.array([0.0, 0.0, 0.5 * reach])
    d = max(float(np.max(hi - lo)), 2.0 * reach) * 1.1 + 2.0 * reach
    return rrb.EyeControls3D(
        position=centre + np.array([0.0, -d, 0.35 * d]), look_target=centre, eye_up=[0.0, 0.0, 1.0]
    )


def _packed_blueprint(meta: RunMeta) -> rrb.Blueprint:
    """Many followers: the arms beside one view per quantity, each showing all N series."""
    views = [
        rrb.TimeSeriesView(name="y_i and y_r", origin="/followers", contents=["$origin/y", "$origin/y_ref"]),
        rrb.TimeSeriesView(name="e_i = y_i - y_r", origin="/followers", contents=["$origin/error"]),
        rrb.TimeSeriesView(name="held u_i", origin="/followers", contents=["$origin/u"]),
        rrb.TimeSeriesView(name="weight norms", origin="/followers/weights"),
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="arms", origin="/world", eye_controls=_eye(meta)),
            rrb.Grid(*views, grid_columns=2, name="all followers"),
            column_shares=[2, 3],
        ),
        rrb.TimePanel(timeline=TIMELINE),
        collapse_panels=True,
    )


def _follower_tab(i: int, groups: dict[str, list[str]]) -> rrb.Grid:
    """Follower ``i``'s grid: tracking, control & events, weight norms, inter-event with K_u,
    applied torque with saturation, and the identifier / RBF basis views when those are logged."""
    o = f"/followers/{i}"
    weights = []
    if groups["norms"]:  # a controller without networks (PD) has none: no empty view (rerun warns on one)
        weights.append(
            rrb.TimeSeriesView(
                name=f"{i}: weights", origin=f"{o}/weights", contents=[f"$origin/{w}" for w in groups["norms"]]
            )
        )
    extra = []
    if groups["identifier"]:
        extra.append(
            rrb.TimeSeriesView(
                name=f"{i}: identifier ĥ_k vs true h*_k",
                origin=f"{o}/weights",
                contents=[f"$origin/{w}" for w in groups["identifier"]],
            )
        )
    if groups["basis"]:
        extra.append(
            rrb.TimeSeriesView(
                name=f"{i}: RBF basis activation max S",
                origin=f"{o}/weights",
                contents=[f"$origin/{w}" for w in groups["basis"]],
            )
        )
    return rrb.Grid(
        rrb.TimeSeriesView(name=f"{i}: tracking", origin=o, contents=["$origin/y", "$origin/y_ref", "$origin/error"]),
        rrb.TimeSeriesView(
            name=f"{i}: control & events", origin=o, contents=["$origin/u", "$origin/kappa", "$origin/events"]
        ),
        *weights,
        rrb.TimeSeriesView(name=f"{i}: inter-event, K_u", origin=o, contents=["$origin/inter_event", "$origin/K_u"]),
        rrb.TimeSeriesView(
            name=f"{i}: applied torque, saturation", origin=o, contents=["$origin/applied", "$origin/saturated"]
        ),
        *extra,
        grid_columns=2,
        name=f"follower {i}",
    )


def default_blueprint(meta: RunMeta) -> rrb.Blueprint:
    """The layout ``rerun run.rrd`` opens on: the arms in 3D beside one tab per follower.

    Each follower tab is a grid of time series: tracking (y, y_ref, error), control (u, κ,
    events), weight norms, and inter-event intervals with K_u. Above :data:`PACK_ABOVE` followers,
    one view per quantity with every follower in it.
    """
    if packed(meta):
        return _packed_blueprint(meta)
    # the weights the controller reports: norms, the identifier's ĥ beside the true h* (when logged),
    # and how active each RBF basis is (max_l S_l) — each group in its own view
    groups = {
        "norms": [w for w in meta.weight_names if w.startswith(("W_", "gap_"))],
        "identifier": [w for w in meta.weight_names if w.startswith(("h_hat_", "h_true_"))],
        "basis": [w for w in meta.weight_names if w.startswith("S_max_")],
    }
    tabs = [_follower_tab(i, groups) for i in range(1, meta.n_followers + 1)]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="arms", origin="/world", eye_controls=_eye(meta)),
            rrb.Tabs(*tabs, name="followers"),
            column_shares=[2, 3],
        ),
        rrb.TimePanel(timeline=TIMELINE),
        collapse_panels=True,
    )
