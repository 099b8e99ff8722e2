"""Variants of the thesis' 5.1 quoted on docs/thesis.rst that ``robustid study`` does not run.

Run ``python benchmarks/thesis_variants.py [--seeds 50]`` (about 15 s on 2 cores): the
medians over the same records and seeds as ``robustid study contamination`` of

* Hampel PLID with the rejection guard on (``max_rejections=50``);
* hard rejection (b = 1.4) with the open-loop correction (spec §4);
* hard rejection with ``b = 3.0`` (the thesis' covariance propagation).
"""

from __future__ import annotations

import argparse

from robustid.data.simulation import thesis_plant
from robustid.robust.psi import HardRejection
from robustid.study import Condition, Estimator, run_experiment
from robustid.study.experiments import THESIS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=50)
    args = parser.parse_args()
    conditions = [
        Condition(f"{noise} {100 * eps:g} %", {"noise": noise, "epsilon": eps, "magnitude": 1e3})
        for noise, epsilons in (
            ("symmetric", (0.0, 0.1, 0.15, 0.4)),
            ("one-sided", (0.0, 0.05, 0.1, 0.15, 0.4)),
        )
        for eps in epsilons
    ]
    estimators = [
        Estimator(
            "Hampel, max_rejections=50",
            options={**THESIS, "psi": "hampel_tanh", "max_rejections": 50},
        ),
        Estimator(
            "hard rejection, open-loop corr.",
            options={**THESIS, "psi": "reject", "open_loop_correction": True},
        ),
        Estimator("HardRejection(3.0)", options={**THESIS, "psi": HardRejection(3.0)}),
    ]
    result = run_experiment(
        "thesis_variants", conditions, estimators, thesis_plant(), seeds=args.seeds,
        n_samples=2000,
    )
    print(f"median final log10 parameter error, {args.seeds} seeds x 2000 samples")
    print(result.summary().round(2).to_string())


if __name__ == "__main__":
    main()
