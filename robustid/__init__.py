"""robustid — robust online system identification.

The robust Pseudo-Linear Identification (PLID) algorithm: a Kalman-filter-type joint
estimator of the states and the transfer-function parameters of a SISO discrete-time
plant, made robust with M-estimator influence functions ψ, with a filterpy-style
``predict``/``update`` API and python-control ``TransferFunction`` results.
"""

import importlib

from . import _moved

__version__ = "0.1.0"
_moved.install()  # the old paths of the modules moved in 0.2 (robustid.esr, ...)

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
    "LTS": "robust.offline",
    "LMS": "robust.offline",
    "arx_regressors": "robust.offline",
    "screen_outliers": "robust.offline",
    "initial_guess": "robust.offline",
    "identify": "identification",
    "identify_many": "identification.streams",
    "identify_ss": "subspace",
    "StateSpaceModel": "subspace",
    "Identification": "identification",
    "OutlierWarning": "identification",
    "ExcitationWarning": "robust.offline",
    "Model": "identification.results",
    "FrequencyResponse": "identification.results",
    "select_structure": "identification.selection",
    "StructureSelection": "identification.selection",
    "refine": "likelihood",
    "loglike": "likelihood",
    "MLResult": "likelihood",
    "ConvergenceWarning": "likelihood",
    "OnlineIdentifier": "online",
    "PLID": "online.plid",
    "RobustPLID": "online.plid",
    "RunHistory": "online.history",
    "DivergenceWarning": "online.divergence",
    "RobustIDWarning": "exceptions",
    "NoFitWarning": "exceptions",
    "Huber": "robust.psi",
    "HampelTanh": "robust.psi",
    "HardRejection": "robust.psi",
    "IMQ": "robust.psi",
    "as_norm": "robust.psi",
    "simulate": "data.simulation",
    "thesis_plant": "data.simulation",
    "fit_percent": "validation",
    "estimate_delay": "validation",
    "scan_delays": "validation",
    "DelayScan": "validation",
    "detrend": "validation",
    "load_daisy": "data.datasets",
    "fetch_daisy": "data.datasets",
}
# public submodules reachable as attributes: name -> the module (some moved into folders
# in 0.2; the old import paths are shims, see robustid._moved)
_SUBMODULES = {
    "datasets": "data.datasets",
    "divergence": "online.divergence",
    "esr": "model.esr",
    "exceptions": "exceptions",
    "metrics": "metrics",
    "simulation": "data.simulation",
    "validation": "validation",
}
# the concept folders (docs/developer.rst), attributes on first use, not in __all__
_FOLDERS = ("data", "filters", "identification", "likelihood", "model", "online", "robust",
            "subspace", "validation")

__all__ = list(_LAZY) + list(_SUBMODULES)


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f".{_SUBMODULES[name]}", __name__)
    elif name in _FOLDERS:
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
