"""Bit-for-bit fingerprint of :func:`robustid.identify`, for changes meant to be exact.

Run ``python benchmarks/fingerprint.py save FILE`` before a change and
``python benchmarks/fingerprint.py check FILE`` after it (about a minute): ``identify`` on
41 records (the thesis plant, 2000 samples, seeds 0-19 clean and with 15 % outliers of
1000; a two-input plant with delays (1, 2) and 10 % spikes) and, for each, digests of
everything a user reads of the result: the parameters, their covariance and standard
errors, the flags, the log-likelihood, AIC, the predictor gain and noise, the robust
pass's history and weights, its divergence events, the start, the refinement's
innovations, the filter's state and the JSON. ``check`` names every field that differs
and exits with status 1 if one does.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import warnings

import numpy as np

import robustid
from robustid import esr, identify
from robustid.data.simulation import simulate, thesis_plant

N = 2000


def digest(*values) -> str:
    """Hex digest of arrays (dtype, shape and bytes) and other values (their repr)."""
    h = hashlib.sha256()
    for v in values:
        if isinstance(v, np.ndarray):
            h.update(f"{v.dtype}{v.shape}".encode())
            h.update(np.ascontiguousarray(v).tobytes())
        else:
            h.update(repr(v).encode())
    return h.hexdigest()[:16]


def fingerprint(result) -> dict[str, str]:
    """The digests of one :class:`robustid.Identification`, by field."""
    ml, start = result.ml, result.start
    return {
        "params": digest(result.params), "bse": digest(result.bse),
        "cov": digest(result.cov_params()), "flags": digest(result.outliers),
        "missing": digest(result.missing), "llf": repr(result.llf), "aic": repr(result.aic),
        "nobs": repr(result.nobs), "K": digest(result.K), "R": repr(result.R),
        "history": digest(result.theta_history), "weights": digest(result.weights),
        "events": repr(result.divergence_events),
        "start": digest(start.theta, start.R, start.outliers, start.method),
        "ml": digest(ml.innovations, ml.innovation_variance, ml.params, ml.noise),
        "json": digest(json.dumps(result.to_dict(), sort_keys=True)),
        "filter": digest(result.filter.x, result.filter.P),
    }


def records():
    """``(name, u, y, order, identify options)`` of the 41 records."""
    for eps in (0.0, 0.15):
        for seed in range(20):
            d = simulate(thesis_plant(), N, epsilon=eps, magnitude=1000.0, random_state=seed)
            yield f"thesis eps={eps} seed={seed}", d.u, d.z, 3, {}
    rng = np.random.default_rng(7)
    st = esr.Structure(2, 2, [1, 2], offset=True)
    u = rng.normal(size=(N, 2))
    y = robustid.validation.simulate(st, [-1.2, 0.5, 1.0, 0.4, 0.5, -0.3, 1.0], u)
    y += 0.05 * rng.normal(size=N)
    bad = rng.random(N) < 0.1
    y[bad] += 10.0 * np.std(y) * rng.choice([-1.0, 1.0], bad.sum())
    yield "two inputs, delays (1, 2)", u, y, 2, {"delay": [1, 2]}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", choices=("save", "check"))
    parser.add_argument("file", help="JSON of the digests")
    args = parser.parse_args(argv)
    found = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, u, y, order, options in records():
            found[name] = fingerprint(identify(u, y, order, random_state=0, **options))
    if args.mode == "save":
        with open(args.file, "w") as f:
            json.dump(found, f, indent=1)
        print(f"saved the fingerprint of {len(found)} records to {args.file}")
        return
    with open(args.file) as f:
        saved = json.load(f)
    differ = [(name, key) for name, fields in saved.items() for key, value in fields.items()
              if found.get(name, {}).get(key) != value]
    for name, key in differ:
        print(f"differs: {name}: {key}")
    print(f"{len(saved)} records: " + ("bit-identical" if not differ else
                                        f"{len(differ)} fields differ"))
    if differ:
        sys.exit(1)


if __name__ == "__main__":
    main()
