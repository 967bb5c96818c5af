"""The runs of one experiment set: each variant is the preset with a few config overrides."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..config import RunConfig


@dataclass(frozen=True)
class Variant:
    """One run of the experiment set: a name, what it is, and the config overrides that make it."""

    name: str
    label: str
    overrides: tuple[tuple[str, Any], ...] = ()

    @property
    def is_etc(self) -> bool:
        return dict(self.overrides).get("controller.trigger") != "continuous"


VARIANTS: tuple[Variant, ...] = (
    Variant("method", "optimal + hybrid ETC (the method)"),
    Variant("continuous", "optimal, updated every period (benchmark)", (("controller.trigger", "continuous"),)),
    Variant("non-optimal", "non-optimal baseline + hybrid ETC", (("controller.kind", "non-optimal"),)),
    Variant("fixed", "ablation: fixed threshold λ only", (("controller.trigger", "fixed"),)),
    Variant("relative", "ablation: relative threshold ϱ|u|+λ* only", (("controller.trigger", "relative"),)),
    Variant("prose", "ablation: prose switch direction", (("controller.switch", "prose"),)),
    Variant("no-identifier", "ablation: identifier laws off (Ŵ_h ≡ 0)", (("controller.identifier", False),)),
)
DEFAULT_PRESETS = ("paper", "tuned")


def variant_config(base: RunConfig, variant: Variant) -> RunConfig:
    """``base`` with the variant's overrides (the preset name is kept)."""
    return base.with_overrides(dict(variant.overrides)) if variant.overrides else base
