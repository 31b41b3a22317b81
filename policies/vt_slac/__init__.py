"""vt_slac: SLAC with visuo-tactile encoders (fusion, fusion_seed, VTT, PoE, Concat). Imports torch and numpy only."""

from vt_slac.algorithm import SLAC
from vt_slac.checks import validate_batch
from vt_slac.config import SlacConfig
from vt_slac.encoders import ENCODERS, make_encoder
from vt_slac.history import ObservationHistory
from vt_slac.replay import SequenceReplay

__all__ = ["ENCODERS", "SLAC", "ObservationHistory", "SequenceReplay", "SlacConfig", "make_encoder", "validate_batch"]
