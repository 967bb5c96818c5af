"""``etc-mujoco tune``: :mod:`.study` (the Optuna study driver), :mod:`.space` (variants, sampling,
constraint margins), :mod:`.outputs` (CSVs, fronts, pareto.png).
"""
