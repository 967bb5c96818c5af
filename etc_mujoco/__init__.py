"""etc-mujoco: the optimal event-triggered distributed RL controller of Wang et al. on MuJoCo arms.

Layout (imports point one way): ``config`` ← {``control``, ``plant``, ``graph``, ``reference``,
``recording``} ← ``sim`` ← ``cli``.
"""

__version__ = "0.1.0"
