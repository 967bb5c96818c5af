"""``python -m etc_mujoco.cli``, as the single-file cli.py allowed (``python -m etc_mujoco`` is the usual way)."""

from . import main

raise SystemExit(main())
