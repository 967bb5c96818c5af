"""Run infrastructure: run directories and provenance, deferred signals, executors, text streams, the
environment checked before MuJoCo is imported. Knows nothing of the controller or the plant.
"""
