"""``report.md``: :mod:`.document` (the section order and the prose sections), :mod:`.tables` (Table I,
K_u, tracking, inter-event, the set, the interpretation), :mod:`.learning` ("Does the learning
matter?"), :mod:`.beyond` ("Beyond the paper"), :mod:`.markdown` (tables, the inputs of a report).
"""
