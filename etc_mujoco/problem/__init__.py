"""The problem the controller solves: the communication graph, the leader's reference and the scores.

:mod:`.graph` (adjacency 𝒜, pinning ℬ, Laplacian ℒ, the checks the paper assumes), :mod:`.reference`
(leader trajectories with analytic derivatives) and :mod:`.metrics` (counts, rates, integrals, K_u).
No MuJoCo here.
"""
