"""Fitting a vehicle file to a measured drive (docs/fit.md): the log cut into segments
(:mod:`.segments`), short estimators with 95 % intervals (:mod:`.estimators`), the compiled
model replaying the log's inputs (:mod:`.replay`) and the report (:mod:`.report`)."""

from .estimators import Estimate, FitResult, Refusal, fit_log

__all__ = ["Estimate", "FitResult", "Refusal", "fit_log"]
