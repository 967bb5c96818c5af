"""``etc-mujoco bench``: the simulation measured against its own floors, as ratios.

:mod:`.cases` holds the cases and :func:`bench`; :mod:`.recorders` the recorder cases (the
recorders against the Foxglove SDK's own cost per message, and against no recorder).
"""

from .cases import QUICK, RECORD_EVERY_LARGE, bench

__all__ = ["bench", "QUICK", "RECORD_EVERY_LARGE"]
