"""Fixed-structure H∞ synthesis (MATLAB ``hinfstruct``): options, the CasADi epigraph NLP, the frequency
exchange, the starts and the result. CasADi is imported inside the functions that build the NLP."""

from .options import HinfstructOptions
from .result import HinfstructResult, StartRecord
from .synthesis import hinfstruct

__all__ = ["hinfstruct", "HinfstructOptions", "HinfstructResult", "StartRecord"]
