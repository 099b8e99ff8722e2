"""robustid — robust online system identification.

The robust Pseudo-Linear Identification (PLID) algorithm: a Kalman-filter-type joint
estimator of the states and the transfer-function parameters of a SISO discrete-time
plant, made robust with M-estimator influence functions ψ, with a filterpy-style
``predict``/``update`` API and python-control ``TransferFunction`` results.
"""

import importlib

__version__ = "0.1.0"

# name -> the submodule defining it. The package imports nothing at start-up (numba,
# statsmodels, python-control, scipy and pandas are slow to import): a name is imported
# on first use (PEP 562), so ``import robustid`` and ``robustid --help`` are fast.
_LAZY = {
    "RLS": "baselines",
    "KalmanParameterEstimator": "baselines",
    "RobustKalmanFilter": "baselines",
    "compare_estimators": "baselines",
    "compare": "baselines",
    "ComparisonResult": "baselines",
    "LTS": "offline",
    "LMS": "offline",
    "arx_regressors": "offline",
    "screen_outliers": "offline",
    "initial_guess": "offline",
    "identify": "identification",
    "identify_many": "streams",
    "identify_ss": "subspace",
    "StateSpaceModel": "subspace",
    "Identification": "identification",
    "OutlierWarning": "identification",
    "ExcitationWarning": "offline",
    "Model": "results",
    "FrequencyResponse": "results",
    "select_structure": "selection",
    "StructureSelection": "selection",
    "refine": "likelihood",
    "loglike": "likelihood",
    "MLResult": "likelihood",
    "ConvergenceWarning": "likelihood",
    "OnlineIdentifier": "online",
    "PLID": "plid",
    "RobustPLID": "plid",
    "RunHistory": "history",
    "DivergenceWarning": "divergence",
    "RobustIDWarning": "exceptions",
    "Huber": "psi",
    "HampelTanh": "psi",
    "HardRejection": "psi",
    "IMQ": "psi",
    "as_norm": "psi",
    "simulate": "simulation",
    "thesis_plant": "simulation",
    "fit_percent": "validation",
    "estimate_delay": "validation",
    "scan_delays": "validation",
    "DelayScan": "validation",
    "detrend": "validation",
    "load_daisy": "datasets",
    "fetch_daisy": "datasets",
}
_SUBMODULES = ("datasets", "divergence", "esr", "exceptions", "metrics", "simulation", "validation")

__all__ = list(_LAZY) + list(_SUBMODULES)


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
