"""The Lichtblick layout of a run (``lichtblick-layout.json``): what ``foxglove-layout.json`` shows,
in the format Lichtblick imports.

foxglove-layout.json is the Foxglove SDK's layout format (``foxglove.layouts``); Lichtblick (the
open-source continuation of Foxglove Studio) imports its own: a ``LayoutData`` object —
``configById`` (one config per panel id ``"<type>!<name>"``), ``globalVariables``, ``userNodes``,
``playbackConfig`` and a react-mosaic ``layout`` tree of panel ids (``first``/``second``,
``direction``, ``splitPercentage``); a ``Tab`` panel holds one such tree per tab. Lichtblick's
``validateLayoutData`` (``packages/suite-base/src/util/layout.ts``) refuses a file without the
first three objects, its 3D panel's type is ``"3D"`` and its Plot draws only series with
``enabled: true``. tests/test_foxglove_client.py imports this file with that code.

The panels: the 3D view of ``/scene`` (frames from ``/tf``, followed frame ``world``) beside one
tab per follower (the first ``tabs``) with the tracking (``y``, ``y_ref``), control & events
(``u``, ``kappa``, ``/events{follower==i}.kappa``) and weight-norm plots — the paths of
:func:`~etc_mujoco.recording.foxglove_scene.foxglove_layout`, element ``i - 1`` of the packed
topics' arrays above :data:`~etc_mujoco.recording.mcap_schemas.PACK_ABOVE` followers.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from ..records import RunMeta
from .foxglove_scene import LAYOUT_WEIGHTS, SCENE_TOPIC, WORLD
from .mcap_schemas import PACK_ABOVE

#: The file every run with a run.mcap gets beside it, as foxglove-layout.json.
LICHTBLICK_LAYOUT_FILE = "lichtblick-layout.json"
#: The key Lichtblick reads a panel's title from (``PANEL_TITLE_CONFIG_KEY`` in its util/layout.ts).
TITLE_KEY = "lichtblickPanelTitle"


def _plot(title: str, series: list[tuple[str, str]]) -> dict[str, Any]:
    """A Plot panel's config (``PlotConfig`` of Lichtblick's panels/Plot/utils/config.ts)."""
    return {
        "paths": [
            {"value": value, "label": label, "enabled": True, "timestampMethod": "receiveTime"}
            for value, label in series
        ],
        "showLegend": True,
        "legendDisplay": "floating",
        "showPlotValuesInLegend": False,
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "isSynced": True,
        "xAxisVal": "timestamp",
        "sidebarDimension": 240,
        TITLE_KEY: title,
    }


def _column(ids: list[str]) -> Any:
    """A react-mosaic column of ``ids``, each the same height."""
    if len(ids) == 1:
        return ids[0]
    return {
        "direction": "column",
        "first": ids[0],
        "second": _column(ids[1:]),
        "splitPercentage": round(100 / len(ids), 2),
    }


def _follower_plots(i: int, packed: bool, weights: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """Follower ``i``'s plots by panel id: tracking, control & events, weights (none if no weights)."""
    if packed:
        s, w, at = "/followers/state", "/followers/weights", f"[{i - 1}]"
    else:
        s, w, at = f"/follower/{i}/state", f"/follower/{i}/weights", ""
    plots = {
        f"Plot!f{i}-tracking": _plot(f"{i}: tracking", [(f"{s}.y{at}", f"y_{i}"), (f"{s}.y_ref", "y_r")]),
        f"Plot!f{i}-control": _plot(
            f"{i}: control & events",
            [
                (f"{s}.u{at}", f"u_{i} (held)"),
                (f"{s}.kappa{at}", f"kappa_{i}"),
                (f"/events{{follower=={i}}}.kappa", "event"),
            ],
        ),
    }
    if weights:
        plots[f"Plot!f{i}-weights"] = _plot(f"{i}: weights", [(f"{w}.{k}{at}", k) for k in weights])
    return plots


def lichtblick_layout(
    n_followers: int = 3, weights: tuple[str, ...] = LAYOUT_WEIGHTS, *, tabs: int = 12
) -> dict[str, Any]:
    """The layout (a ``LayoutData`` dict) for ``n_followers`` with the weight norms ``weights``
    (packed paths above :data:`~etc_mujoco.recording.mcap_schemas.PACK_ABOVE` followers)."""
    packed = n_followers > PACK_ABOVE
    config: dict[str, Any] = {
        "3D!arms": {"followTf": WORLD, "topics": {SCENE_TOPIC: {"visible": True}}, TITLE_KEY: "arms"},
    }
    tab_list = []
    for i in range(1, min(n_followers, tabs) + 1):
        plots = _follower_plots(i, packed, weights)
        config.update(plots)
        tab_list.append({"title": f"follower {i}", "layout": _column(list(plots))})
    config["Tab!followers"] = {"activeTabIdx": 0, "tabs": tab_list}
    return {
        "configById": config,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": {"direction": "row", "first": "3D!arms", "second": "Tab!followers", "splitPercentage": 40},
    }


def write_lichtblick_layout(path: Path, n_followers: int = 3, weights: tuple[str, ...] = LAYOUT_WEIGHTS) -> None:
    """Write :func:`lichtblick_layout` to ``path``, atomically (a reader never sees half a file)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(lichtblick_layout(n_followers, weights), indent=2) + "\n")
    os.replace(tmp, path)


def run_lichtblick_layout(path: Path, meta: RunMeta) -> None:
    """The Lichtblick layout of one run, written to ``path``: its N and the weight norms of
    :data:`~etc_mujoco.recording.foxglove_scene.LAYOUT_WEIGHTS` its controller has (none for PD)."""
    write_lichtblick_layout(path, meta.n_followers, tuple(w for w in LAYOUT_WEIGHTS if w in meta.weight_names))


__all__ = ["LICHTBLICK_LAYOUT_FILE", "lichtblick_layout", "run_lichtblick_layout", "write_lichtblick_layout"]

if __name__ == "__main__":  # regenerate the shipped layout: python -m etc_mujoco.recording.lichtblick_layout
    write_lichtblick_layout(Path(__file__).resolve().parents[2] / "docs" / LICHTBLICK_LAYOUT_FILE)
