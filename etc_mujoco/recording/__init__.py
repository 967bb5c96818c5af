"""Recorders: what the simulation loop hands over, written to ``run.mcap`` and ``run.rrd`` (and live).

:mod:`.factory` (the recorders a run gets, the viewer), :mod:`.mcap_recorder` with
:mod:`.mcap_encode` and :mod:`.mcap_schemas` (the MCAP contract), :mod:`.foxglove_scene` (Foxglove's
3D panel and layout), :mod:`.rerun_recorder` with :mod:`.rerun_blueprint`, :mod:`.geometry` and :mod:`.meshes` (shared
by both views), :mod:`.live` (``--live``), :mod:`.process` with :mod:`.pack` (the recorders in a
process of their own).
"""
