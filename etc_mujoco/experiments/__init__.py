"""The paper's experiments (Sec. IV) side by side with ours: ``etc-mujoco reproduce`` and ``sweep``.

``reproduce`` runs one experiment set per controller preset (default ``paper`` and ``tuned``), all
with the same seed, initial state, disturbances and faults:

=============  ==================================================================  ===========
variant        what                                                                 overrides
=============  ==================================================================  ===========
method         optimal controller + hybrid ETC (eqs. 12–19), the paper's method     —
continuous     the same optimal controller updated every period (Table I, K_u)      trigger
non-optimal    backstepping + identifier + hybrid ETC, no actor–critic (Figs. 7–8)  kind
fixed          ablation: fixed threshold |π| ≥ λ only                               trigger
relative       ablation: relative threshold |π| ≥ ϱ|u| + λ* only                    trigger
prose          ablation: Sec. II-B prose reading of the switch direction            switch
no-identifier  ablation: identifier laws off (Ŵ_h stays at its initial value)       identifier
=============  ==================================================================  ===========

and writes, into a new directory under ``logs/``, every run's directory, ``results.json``,
``table1.csv``, the figures and ``report.md`` (tables, figures, the paper's claims with our
measured value and a verdict, the interpretation choices, versions, seed and the command).

``sweep`` runs a grid of ETC parameters and gains in a process pool and plots the Pareto front of
event savings against RMS tracking error, marking the paper's published operating point.

The verdict criteria are fixed in :mod:`.claims` (``CRITERIA``) and printed in the report; nothing
here tunes the plant, the controller or a metric towards the paper's numbers.

Modules: :mod:`.claims` the paper's published numbers and the verdict rules; :mod:`.variants` the
runs of an experiment set; :mod:`.analysis` the metrics of one preset's set; :mod:`.verdicts` one
verdict per claim; :mod:`.report` ``report.md`` (its sections in :mod:`.report.tables`,
:mod:`.report.learning`, :mod:`.report.beyond`, the building blocks in :mod:`.report.markdown`);
:mod:`.reproduce` and :mod:`.sweep` the two commands' library functions (their ``cmd_*`` live in
:mod:`etc_mujoco.cli.experiments`); :mod:`.ablation` and :mod:`.beyond` the runs of two report
sections; :mod:`.tune` the Optuna search (:mod:`.tune.space`, :mod:`.tune.outputs`).
"""

from .analysis import analyse_family, table_one
from .claims import CRITERIA, PAPER_MEAN_RATE, PAPER_TABLE_I
from .reproduce import ReproduceResult, reproduce
from .sweep import DEFAULT_GRID, PAPER_POINT, grid_points, parse_grid, sweep
from .variants import DEFAULT_PRESETS, VARIANTS, Variant, variant_config
from .verdicts import verdicts

__all__ = [
    "VARIANTS",
    "Variant",
    "DEFAULT_PRESETS",
    "variant_config",
    "PAPER_TABLE_I",
    "PAPER_MEAN_RATE",
    "CRITERIA",
    "reproduce",
    "ReproduceResult",
    "sweep",
    "analyse_family",
    "verdicts",
    "table_one",
    "parse_grid",
    "grid_points",
    "DEFAULT_GRID",
    "PAPER_POINT",
]
