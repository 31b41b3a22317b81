"""Visuo-tactile encoders behind one interface (see ``base.VisuoTactileEncoder``) and their registry."""

from __future__ import annotations

from vt_slac.config import SlacConfig
from vt_slac.encoders.ablations import ConcatHistoryEncoder, FusionEndOfStepEncoder
from vt_slac.encoders.base import VisuoTactileEncoder, contact_labels
from vt_slac.encoders.concat import ConcatEncoder
from vt_slac.encoders.fusion import FusionEncoder
from vt_slac.encoders.fusion_seed import FusionSeedEncoder
from vt_slac.encoders.poe import PoEEncoder, product_of_experts
from vt_slac.encoders.vtt import VTTEncoder

#: name -> class: the one list of encoders (``SlacConfig.encoder``, the app's ``--encoder`` and the tests read it).
#: A new encoder is one line here plus its own module.
REGISTRY: dict[str, type[VisuoTactileEncoder]] = {
    "fusion": FusionEncoder, "vtt": VTTEncoder, "poe": PoEEncoder, "concat": ConcatEncoder,
    "fusion_seed": FusionSeedEncoder,
    "fusion_k1": FusionEndOfStepEncoder, "concat_history": ConcatHistoryEncoder,  # the input ablation
}
ENCODERS: tuple[str, ...] = tuple(REGISTRY)


def make_encoder(name: str, config: SlacConfig, wrench_history_len: int) -> VisuoTactileEncoder:
    """The encoder ``name`` (one of ``ENCODERS``) built from ``config``; ``config.encoder`` is not consulted."""
    if name not in REGISTRY:
        raise ValueError(f"unknown encoder {name!r}; valid encoders: {', '.join(REGISTRY)}")
    if isinstance(wrench_history_len, bool) or not isinstance(wrench_history_len, int) or wrench_history_len < 1:
        raise ValueError(f"wrench_history_len={wrench_history_len!r}: expected a positive int (K)")
    return REGISTRY[name](config, wrench_history_len)


__all__ = ["ENCODERS", "REGISTRY", "VisuoTactileEncoder", "contact_labels", "make_encoder", "product_of_experts"]
