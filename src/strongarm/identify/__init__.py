"""Identification: from a recording to a model with confidence intervals (issue 9).

One concept a module: :mod:`.data` (reading and checking recordings),
:mod:`.spectra` (Welch H1, coherence, the instrumented closed-loop estimate),
:mod:`.models` (the parametric models, named by their config keys),
:mod:`.fit` (weighted least squares, multi-start, covariance and intervals),
:mod:`.timefit` (the time-domain output-error refinement on the recorded samples),
:mod:`.bootstrap` (intervals by resampling segments), :mod:`.order`
(AIC/BIC and held-out validation), :mod:`.quality` (VAF, NRMSE, whiteness),
:mod:`.compare` (time-domain prediction), :mod:`.population` (several people),
:mod:`.writeconfig` (a config with the fitted block), :mod:`.reproduce`
(Part II App. A and the published arm parameters) and :mod:`.cli`.
Results are dataclasses; nothing here prints or plots.
"""

__all__ = ["FrequencyData", "TimeData", "load_data", "FitResult", "Parameter", "Model", "make_model"]  # fit: identify.fit.fit

_WHERE = {"FrequencyData": "data", "TimeData": "data", "load_data": "data", "FitResult": "fit",
          "Parameter": "fit", "Model": "models", "make_model": "models"}


def __getattr__(name):  # lazy: `strongarm identify`'s parser is built by every command, scipy is not needed there
    if name in _WHERE:
        import importlib

        return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(name)
