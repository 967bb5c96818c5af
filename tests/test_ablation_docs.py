"""docs/reproduction.md's learning-ablation table is what the shipped code computes: two of its rows
(no learning and the gradient law on a linear basis, inertia +50 %) rerun with the block's seeds and
formatted by the same function must appear in the file verbatim."""

from __future__ import annotations

import re

from etc_mujoco import config as C
from etc_mujoco.experiments import ablation as A
from etc_mujoco.experiments import ablation_docs as D
from etc_mujoco.experiments.formatting import fmt
from etc_mujoco.experiments.report.markdown import md_table


def test_docs_ablation_rows_equal_a_rerun():
    text = (C.ROOT / "docs" / "reproduction.md").read_text()
    head = re.search(r"--seeds (\d+) --seed (\d+)", text[text.index(D.BEGIN) :])
    assert head is not None, "the block names its command"
    seeds, seed = int(head.group(1)), int(head.group(2))
    rows = D.table_rows(text)
    assert len(rows) == 2 * (len(A.ABLATION_VARIANTS) + len(A.STUDY_VARIANTS)) + 2 * len(A.PRESET_VARIANTS)
    cfg = C.load(overrides={"sim.seed": seed})
    entries, _ = A.run_ablation(cfg, seeds=seeds, only=("gradient linear",), scenarios=("inertia +50 %",))
    assert {e["variant"] for e in entries} == {"no-learning", "gradient linear"}
    table = A.markdown(entries, "rad", 10.0, cfg.metrics.settle_after, md_table, fmt)
    for row in table.splitlines()[2:]:
        assert row in rows, row


def test_replace_block_keeps_the_rest_and_needs_the_markers():
    text = f"before\n{D.BEGIN}\nold\n{D.END}\nafter\n"
    assert D.replace_block(text, f"{D.BEGIN}\nnew\n{D.END}") == f"before\n{D.BEGIN}\nnew\n{D.END}\nafter\n"
    try:
        D.replace_block("no markers", "x")
    except ValueError as exc:
        assert "markers" in str(exc)
    else:
        raise AssertionError("a file without the block must be refused")
