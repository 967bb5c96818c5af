"""The plant: the MuJoCo scene of the followers and everything read from or written to it.

:mod:`.scene` composes and compiles the MJCF, :mod:`.follower_index` finds each follower's joint and
motor by name, :mod:`.plant` does state I/O, actuation and disturbance injection, :mod:`.physics_steps`
watches MuJoCo's divergence warnings, :mod:`.period_times` holds the time-only constants of a period,
:mod:`.geoms` the visible geometry, :mod:`.nominal` what the MJCF says for the controller (effective
inertia, limits, "auto" settings, the pre-run check) and :mod:`.noise` the Wiener increments.
"""
