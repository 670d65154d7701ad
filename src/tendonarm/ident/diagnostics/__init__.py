"""What an identification reports: its result, its verdict (a code and a reason) and its
figures."""

from tendonarm.ident.diagnostics.result import IdentificationResult, IdentificationTrack
from tendonarm.ident.diagnostics.verdict import Verdict, VerdictCode, judge

__all__ = ["IdentificationResult", "IdentificationTrack", "Verdict", "VerdictCode", "judge"]
