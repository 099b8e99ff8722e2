"""The ``robustid`` console script.

``robustid demo`` identifies the thesis plant through 10 % one-sided outliers of
magnitude 1000 and prints the true transfer function beside the non-robust and the
robust PLID estimates and their log10 normalised parameter errors.

``robustid identify FILE.csv --order N|auto --delay K|auto`` identifies a plant from
the columns of a CSV file with a header (:func:`robustid.identify`; ``--u u1,u2`` for
several inputs, ``--time-column t`` for the sample time), prints the transfer function,
the flagged share and, with ``--validate FILE2``, the fit on a validation file; ``--json``
writes the model (all that rebuilds it) and ``--plot`` the final model's figure
(:meth:`robustid.Identification.plot`).

``robustid validate MODEL.json FILE.csv`` prints the fit % of a saved model on new data
(``--offset estimate|model|none``: the file's own operating point, fitted by default, the
model's, or none; ``identify --validate-offset`` likewise). A file with another number of
inputs than the model is an error; another sample time and a negative fit are warned
about on stderr.

``robustid study NAME`` runs an experiment of the thesis' simulation study
(:mod:`robustid.study`; ``all`` for every one, ``--list`` to list them) and writes its
figure (PNG), its table (CSV) and a summary of median final errors (CSV) into ``--out``.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
import json
import os
import pathlib
import sys
import threading
import time
import warnings

from ._csv import read_csv, read_table

# Only the standard library at import: numpy, numba, scipy, statsmodels, python-control
# and pandas are imported by the subcommand that needs them, so --help is fast.

__all__ = ["main"]

#: ``--offset`` of ``validate`` (``--validate-offset`` of ``identify``): as ``offset=`` of
#: :meth:`robustid.Model.compare` (the list is here: numpy is not imported for --help).
OFFSETS = ("estimate", "model", "none")
#: ``--psi`` of ``identify``: :func:`robustid.robust.psi.psi_names` (a test checks it).
PSI_NAMES = ("hampel_tanh", "huber", "identity", "imq", "ls", "none", "reject")


def _format_tf(tf) -> str:
    """One-line ``num / den`` of a SISO transfer function in powers of z."""

    import numpy as np

    def poly(c) -> str:
        c = np.atleast_1d(np.squeeze(c))
        deg = c.size - 1
        terms = []
        for i, ci in enumerate(c):
            p = deg - i
            z = "" if p == 0 else ("z" if p == 1 else f"z^{p}")
            if abs(ci) < 5e-5:  # zero at the printed precision
                continue
            coef = f"{ci:+.4f}"
            terms.append(f"{coef} {z}".strip() if z else coef)
        return " ".join(terms) if terms else "0"

    return f"({poly(tf.num[0][0])}) / ({poly(tf.den[0][0])})"


@contextlib.contextmanager
def _progress(desc: str, after: float = 2.0):
    """Show the elapsed time on stderr (tqdm; a terminal only) once the block has run
    ``after`` seconds, refreshed twice a second, and remove it when the block ends."""
    from tqdm import tqdm

    done = threading.Event()

    def show() -> None:
        if done.wait(after):
            return
        with tqdm(desc=desc, bar_format="{desc}: {elapsed}", disable=None, leave=False) as bar:
            while not done.wait(0.5):
                bar.refresh()

    thread = threading.Thread(target=show, daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()


def _demo(args: argparse.Namespace) -> int:
    from . import metrics
    from .data.simulation import simulate, thesis_plant
    from .identification import identify
    from .online.divergence import DivergenceWarning
    from .online.plid import PLID, RobustPLID

    data = simulate(
        thesis_plant(), args.samples, epsilon=args.epsilon, magnitude=args.magnitude,
        random_state=args.seed,
    )
    options = dict(R=0.02, Q=0.02, P0=1e3)
    estimators = {
        "non-robust PLID": PLID(3, **options),
        "robust PLID (Hampel)": RobustPLID(3, psi="hampel_tanh", **options),
    }
    print(
        f"Thesis plant, {args.samples} samples, {100 * args.epsilon:g} % one-sided outliers "
        f"of magnitude {args.magnitude:g} (seed {args.seed}; {int(data.outliers.sum())} outliers)"
    )
    print(f"  {'true plant':<26} {_format_tf(data.tf)}")
    for name, estimator in estimators.items():
        start = time.perf_counter()
        with warnings.catch_warnings(), _progress(name):
            warnings.simplefilter("ignore", DivergenceWarning)
            estimator.batch_filter(data.z, us=data.u)
        elapsed = time.perf_counter() - start
        err = metrics.parameter_error(estimator.theta, data.theta)
        _print_estimate(name, estimator.tf, err, elapsed)
    start = time.perf_counter()
    with _progress("identify()"):
        result = identify(data.u, data.z, 3, offset=False, random_state=args.seed)
    elapsed = time.perf_counter() - start
    err = metrics.parameter_error(result.tf, data.theta)
    _print_estimate("identify() (noise unknown)", result.tf, err, elapsed)
    from ._first_use import _LISTENER, STATE

    if _LISTENER.printed:  # a kernel was compiled in this run, not loaded from the cache
        print("(timings include the one-off compilation of the numba kernels on first use)")
    elif STATE.announced:  # the kernels ran as Python while they compiled in the background
        print("(timings of the kernels' Python source: they were still compiling, once)")
    return 0


def _print_estimate(name: str, tf, err: float, elapsed: float) -> None:
    print(f"  {name:<26} {_format_tf(tf)}   log10 error {err:+.2f}   ({elapsed:.2f} s)")


def _columns(text: str) -> list[str]:
    names = [c.strip() for c in text.split(",") if c.strip()]
    if not names:
        raise ValueError(f"--u must name at least one column, got {text!r}")
    return names


def _int_or_auto(name: str):
    def parse(text: str):
        if text == "auto":
            return text
        try:
            values = [int(v) for v in text.split(",")]
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{name} must be an integer, a comma-separated list or 'auto', got {text!r}"
            ) from None
        return values[0] if len(values) == 1 else values

    return parse


def _psi(value: str) -> str:
    """``--psi``: the name it stands for (a former alias warns), checked by ``choices``."""
    from .robust.psi import psi_name

    try:
        return psi_name(value)
    except ValueError:
        return value  # argparse names the choices


def _identify(args: argparse.Namespace) -> int:
    import numpy as np

    from .identification import identify

    init = None if args.init == "none" else args.init
    if init is None and args.R is None:
        raise ValueError("--init none needs --R (the noise variance is estimated by the start)")
    ucols = _columns(args.u)
    table = read_table(args.file, [*ucols, args.y], args.time_column)
    with _progress(f"identifying {args.file}"):
        result = identify(
            table, u=ucols, y=args.y, order=args.order, delay=args.delay, offset=args.offset,
            psi=args.psi, init=init, refine=None if args.refine == "none" else args.refine,
            dt=args.dt, R=args.R, Q=args.Q, window=args.window, random_state=args.seed,
        )
    n = result.outliers.size
    share = 100.0 * result.outliers.sum() / max(n, 1)
    print(
        f"identified order {result.order}, delay {list(result.delay)}, "
        f"{int(result.outliers.sum())} of {n} samples flagged ({share:.1f} %):"
    )
    for j, name in enumerate(result.u_names):
        print(f"  {name} -> {result.y_name}: {_format_tf(result.tf[0, j])}   dt = {result.dt:g}")
    if result.time_unit == "sample":
        print("  dt = 1 assumed (no --time-column, no --dt): times are sample numbers, "
              "frequencies in rad/sample")
    if result.structure.offset:
        print(f"  offset c = {result.c:.6g} (y0 = {result.y0:.6g} at u0 = "
              f"{np.round(result.u0, 6).tolist()})")
    if args.validate:
        fit = _score(result, args.validate, ucols, args.y, args.time_column,
                     args.validate_offset, "identify")
        print(f"validation fit on {args.validate}: {fit:.2f} %")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result.to_dict(), fh, indent=2)
    if args.plot:
        result.plot().savefig(args.plot)
    return 0


def _validate(args: argparse.Namespace) -> int:
    from .identification.results import Model

    try:
        with open(args.model) as fh:
            model = Model.from_dict(json.load(fh))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{args.model}: not a model JSON ({exc})") from None
    ucols = _columns(args.u) if args.u else list(model.u_names)
    ycol = args.y or model.y_name
    fit = _score(model, args.file, ucols, ycol, args.time_column, args.offset, "validate")
    print(f"fit of {args.model} on {args.file}: {fit:.2f} %")
    return 0


def _score(model, path: str, ucols: list[str], ycol: str, time_column: str | None,
           offset: str, command: str) -> float:
    """The fit % of ``model`` on the CSV file (:meth:`~robustid.Model.compare`, the time
    index's gaps missing): an error when the file holds another number of inputs than the
    model, a warning on stderr when its sample time differs and when the fit is negative."""
    if len(ucols) != model.dim_u:
        raise ValueError(f"the model has {model.dim_u} input(s) {list(model.u_names)}, "
                         f"--u names {len(ucols)}: {ucols}")
    header = list(read_csv(path, [*ucols, ycol], ucols).columns)
    others = [c for c in header if c not in (ycol, time_column)]
    if ycol in header and any(c not in header for c in ucols) and len(others) != model.dim_u:
        raise ValueError(
            f"the model has {model.dim_u} input(s) {ucols}, {path} has {len(others)} "
            f"input column(s) {others} beside the output {ycol!r}"
        )
    table = read_table(path, [*ucols, ycol], time_column)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fit = model.compare(table[ucols], table[ycol], offset=offset).fit
    for w in caught:  # the sample time of the file against the model's, named
        print(f"robustid {command}: warning: {path}: {w.message}", file=sys.stderr)
    if fit < 0:
        print(
            f"robustid {command}: warning: the fit on {path} is negative ({fit:.4g} %): the "
            "model predicts this record worse than its mean does. Is it a model of this "
            "plant, with the right columns and sample time?", file=sys.stderr,
        )
    return fit


def _study(args: argparse.Namespace) -> int:
    from . import study  # matplotlib and pandas only when a study is asked for

    if args.list:
        for name, experiment in study.EXPERIMENTS.items():
            print(f"{name:<20} {experiment.__doc__.strip().splitlines()[0]}")
        return 0
    names = list(study.EXPERIMENTS) if args.name == "all" else [args.name]
    unknown = [n for n in names if n not in study.EXPERIMENTS]
    if args.name is None or unknown:
        raise ValueError(
            f"name must be one of {', '.join(study.EXPERIMENTS)} or 'all', got {args.name!r}"
        )
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    workers = args.workers or os.cpu_count() or 1
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    executor = concurrent.futures.ProcessPoolExecutor(workers) if workers > 1 else None
    try:
        for name in names:
            start = time.perf_counter()
            options = {} if args.samples is None else {"n_samples": args.samples}
            result = study.EXPERIMENTS[name](
                seeds=args.seeds, executor=executor, progress=sys.stderr.isatty(), **options
            )
            result.figure.savefig(out / f"{name}.png", dpi=110)
            result.table.to_csv(out / f"{name}.csv", index=False)
            summary = result.summary()
            summary.to_csv(out / f"{name}_summary.csv")
            elapsed = time.perf_counter() - start
            print(f"{name}: {len(result.table)} runs in {elapsed:.1f} s -> {out}/{name}.png, .csv")
            print(summary.round(2).to_string(), end="\n\n")
    finally:
        if executor is not None:
            executor.shutdown()
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="robustid", description="Robust online system identification (robust PLID)."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="identify the thesis plant through outliers")
    demo.add_argument("--samples", type=int, default=2000, help="number of samples (2000)")
    demo.add_argument("--epsilon", type=float, default=0.10, help="outlier share (0.10)")
    demo.add_argument("--magnitude", type=float, default=1000.0, help="outlier size (1000)")
    demo.add_argument("--seed", type=int, default=0, help="random seed (0)")
    demo.set_defaults(func=_demo)
    ident = sub.add_parser("identify", help="identify a plant from a CSV file")
    ident.add_argument("file", help="CSV file with a header")
    ident.add_argument(
        "--order", type=_int_or_auto("--order"), required=True, help="model order n, or auto"
    )
    ident.add_argument(
        "--delay", type=_int_or_auto("--delay"), default=1,
        help="input delay nk (one, or one per input: 0,3; 0 is a direct feedthrough), or auto (1)",
    )
    ident.add_argument("--u", default="u", help="input column(s), comma-separated (u)")
    ident.add_argument("--y", default="y", help="output column (y)")
    ident.add_argument(
        "--offset", action=argparse.BooleanOptionalAction, default=True,
        help="estimate the operating point (default: yes)",
    )
    ident.add_argument(
        "--psi", default="hampel_tanh", type=_psi, choices=PSI_NAMES,
        help="psi of the robust pass (hampel_tanh; ls, identity, none: least squares)",
    )
    ident.add_argument(
        "--init", default="lts", choices=["lts", "lms", "mm", "huber", "none"], help="start (lts)"
    )
    ident.add_argument("--refine", default="ml", choices=["ml", "none"], help="last stage (ml)")
    ident.add_argument("--R", type=float, help="measurement-noise variance (estimated)")
    ident.add_argument("--Q", type=float, help="state-noise variance (estimated)")
    ident.add_argument("--seed", type=int, default=0, help="seed of the robust start (0)")
    ident.add_argument("--window", type=int, help="samples of the offline start (all)")
    ident.add_argument(
        "--dt", type=float,
        help="sample time in s (default: from --time-column, else 1); with an integer "
        "--time-column, the time of one sample number",
    )
    ident.add_argument(
        "--time-column",
        help="column of times giving dt: seconds, dates, or integer sample numbers (with --dt)",
    )
    ident.add_argument("--validate", metavar="FILE2", help="CSV file to report the fit on")
    ident.add_argument(
        "--validate-offset", choices=OFFSETS, default="estimate",
        help="operating point of FILE2: fitted to it (estimate), the model's, or none "
        "(data in deviations) (estimate)",
    )
    ident.add_argument("--json", help="write the model as JSON to this file")
    ident.add_argument(
        "--plot", help="save the final model's figure (fit, flagged samples, weights) to this file"
    )
    ident.set_defaults(func=_identify)
    val = sub.add_parser("validate", help="fit %% of a saved model (JSON) on a CSV file")
    val.add_argument("model", help="model JSON written by robustid identify --json")
    val.add_argument("file", help="CSV file with a header")
    val.add_argument("--u", help="input column(s) (the model's)")
    val.add_argument("--y", help="output column (the model's)")
    val.add_argument("--time-column", help="column of times (checked to be regular)")
    val.add_argument(
        "--offset", choices=OFFSETS, default="estimate",
        help="operating point of the file: fitted to it (estimate), the model's, or none "
        "(data in deviations) (estimate)",
    )
    val.set_defaults(func=_validate)
    st = sub.add_parser("study", help="run the thesis' simulation study (figures, tables)")
    st.add_argument("name", nargs="?", help="experiment name, or 'all'")
    st.add_argument("--list", action="store_true", help="list the experiments")
    st.add_argument("--seeds", type=int, default=10, help="Monte Carlo seeds (10)")
    st.add_argument("--samples", type=int, help="samples per run (the experiment's default)")
    st.add_argument("--out", default="study", help="output folder (./study)")
    st.add_argument("--workers", type=int, help="worker processes (all cores)")
    st.set_defaults(func=_study)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``robustid`` console script; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, TypeError, OSError) as exc:
        print(f"robustid {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
