"""``--live``: a run streamed, while it goes, to a rerun viewer and/or Foxglove/Lichtblick clients.

:mod:`.session` (``--live`` parsed and opened: :class:`~.session.Live`), :mod:`.foxglove_server`
(the Foxglove SDK's WebSocket server and the recorder that re-sends each topic's last message to a
late subscriber), :mod:`.gate` (the loopback gate in front of it: subprotocols, Origin and Host),
:mod:`.rerun_stream` (the rerun gRPC stream in a process of its own, with bounded waits).
"""
