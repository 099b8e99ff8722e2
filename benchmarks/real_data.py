"""Real measured data: the DaISy protocol of ``../shared/data/daisy/README.md`` (issue 12).

Two real records (DaISy 96-006 "dryer" and 99-001 "heating_system"; De Moor (ed.),
DaISy, KU Leuven), read from ``<repo>/../shared/data/daisy`` (``--data DIR`` elsewhere;
``robustid.fetch_daisy`` downloads them). The protocol:

* first 2/3 of each record for estimation, the last 1/3 for validation;
* fit on the *raw* estimation part (offsets are the estimator's job), with 0, 5, 15 or
  30 % of its samples replaced by spikes at mean ± 10 sd of the clean estimation ``y``
  (random sign), seeds 0–4 (the same spikes for every method);
* score on the clean, raw validation part through the public call
  ``model.compare(u_val, y_val, offset="estimate").fit``: MATLAB's NRMSE fit of the
  free-run simulation with the initial state (``compare(..., 'InitialCondition', 'e')``)
  and the validation part's own operating point fitted by least squares — what the
  README's "each part mean-removed for scoring" does (the model's dynamics from the
  mean-removed validation input against the mean-removed validation output), with the
  constant fitted instead of fixed at the means (never lower, within a fraction of a
  point on these records). The "model's offset" column scores the model with its own
  estimated offset (``offset="model"``) on the raw validation data instead.

Methods: least-squares ARX on the mean-removed estimation data with the known delay
(numpy ``lstsq``, the README's reference column) and ``robustid.identify(u, y, order,
delay=…, offset=True, random_state=seed)`` on the raw data. Until identify takes
``delay``/``offset`` the script says so and fits identify on mean-removed data with
delay 1 (the dead time must then come out of the numerator).

``--sweep`` runs identify over dryer orders 1–8, heating orders 1–6, delays 1–4, every
contamination level and seed on the raw data and counts the exceptions (there must be
none), printing each failure with the last line of its traceback.

``--auto`` compares ``identify(u, y, "auto", delay="auto")`` with the best fixed
structure on every single-output shared record (spikes 0, 15 and 30 %, ``--levels``;
seed 0; ``--records`` picks labels):
orders 1–10, the README's delays and 0 (one delay for every input), printing per record
the chosen structure and its fit, the best fixed ``(order, delay)`` and its fit, and the
gap (:func:`auto`).

``--full-sweep`` (issue 23) runs identify over every shared record (dryer, heating,
ballbeam, the CD-player arm per output and 2 → 2, the thermic wall), orders 1–10, the
README's delays and 0, both families (``model="tf"`` where the record has one output, and
``model="ss"``), spikes 0, 15 and 30 % (``--levels``), seed 0 (``--seeds``) per level, and counts
the exceptions (a ``ValueError`` apart, as refused with a clear error), the non-finite
fits and the runs that warn :class:`~robustid.NoFitWarning` (``--records`` picks labels).

``--corpus`` runs the same protocol (spikes 0, 15 and 30 %) on the further shared records
(ballbeam at its best clean order of 1–10, the CD-player arm's two channels, the thermic
wall's two inputs, and the arm's two outputs together, fitted by the state-space family
``identify(..., model="ss")`` and scored per output as the README's N4SID: the model's
dynamics on the mean-removed validation part, :func:`score_ss`) and prints the README's
clean-data peers (LS ARX, SIPPY, N4SID) beside robustid's fits.

Usage::

    python benchmarks/real_data.py [--out FILE] [--data DIR]
    python benchmarks/real_data.py --sweep [--out FILE]
    python benchmarks/real_data.py --corpus [--out FILE]
    python benchmarks/real_data.py --auto [--records LABEL ...] [--levels 0 15 30]
    python benchmarks/real_data.py --full-sweep [--records LABEL ...] [--levels 0 15 30]
                                                [--seeds 0 1 2 3 4] [--families tf ss]
"""

from __future__ import annotations

import argparse
import inspect
import itertools
import math
import sys
import time
import traceback
import warnings
from pathlib import Path

import numpy as np

import robustid
from robustid import esr
from robustid.identification.selection import ORDERS

ROOT = Path(__file__).resolve().parents[1]
# ../shared/data/daisy beside the repository root (or beside a parent, for a worktree)
DATA = next(
    (p / "shared/data/daisy" for p in ROOT.parents if (p / "shared/data/daisy").is_dir()),
    ROOT.parent / "shared/data/daisy",
)

LEVELS = (0, 5, 15, 30)  # % of the estimation samples replaced by spikes
SEEDS = range(5)
SPIKE_SD = 10.0
CONFIGS = [("dryer", 2, 3), ("dryer", 3, 3), ("heating_system", 2, 2), ("heating_system", 3, 2)]
SWEEP_ORDERS = {"dryer": range(1, 9), "heating_system": range(1, 7)}
SWEEP_DELAYS = range(1, 5)
# clean-data validation fits of the README (least-squares ARX, SIPPY OE, N4SID)
PEERS = {
    ("dryer", 3): (91.7, 91.8, 91.2),
    ("heating_system", 2): (75.9, 92.6, 92.9),
    ("heating_system", 3): (77.5, 92.3, 89.8),
}
SHORT = {"dryer": "dryer", "heating_system": "heating"}


def load(data_dir: Path):
    """``{name: (estimation, validation)}`` of the two records of the table."""
    return {name: load_one(data_dir, name) for name in ("dryer", "heating_system")}


def load_one(data_dir: Path, name: str):
    """``(estimation, validation)``: the first 2/3 and the last 1/3 of record ``name``."""
    return robustid.load_daisy(data_dir / f"{name}.dat").split(2 / 3)


def contaminate(y: np.ndarray, percent: int, seed: int) -> np.ndarray:
    """``percent`` % of the samples replaced by mean ± 10 sd of ``y`` (random sign)."""
    out = y.copy()
    if percent == 0:
        return out
    rng = np.random.default_rng([seed, percent])
    count = int(round(percent / 100 * y.size))
    idx = rng.choice(y.size, count, replace=False)
    sign = rng.choice([-1.0, 1.0], count)
    out[idx] = y.mean() + sign * SPIKE_SD * y.std()
    return out


def ls_arx(u: np.ndarray, y: np.ndarray, order: int, delay: int) -> np.ndarray:
    """Least-squares ARX ``y[k+1] = -Σ a_i y[k+1-i] + Σ_j Σ_i b_ji u_j[k+2-i-nk]`` (and
    ``b0_j u_j[k+1]`` for ``nk = 0``): ``[a, b_1, …, b_m, (b0_j …)]`` (``u`` of shape (N,)
    or (N, m), one delay for every input)."""
    n = order
    phi, target, _ = robustid.arx_regressors(u.reshape(y.size, -1), y, n, delay=delay)
    p = np.linalg.lstsq(phi, target, rcond=None)[0]
    return np.r_[-p[:n], p[n:]]


def identify_supports_delay() -> bool:
    params = inspect.signature(robustid.identify).parameters
    return "delay" in params and "offset" in params


def run_identify(u, y, order, delay, seed, native: bool):
    """(model, native): robustid.identify on the raw estimation data."""
    if native:
        try:
            res = robustid.identify(u, y, order, delay=delay, offset=True, random_state=seed)
        except TypeError as err:
            if "delay" not in str(err) and "offset" not in str(err):
                raise
            native = False
        else:
            return res, True
    res = robustid.identify(u - u.mean(), y - y.mean(), order, random_state=seed)
    return robustid.Model(esr.Structure(order), np.r_[res.a, np.ravel(res.b)]), False


def compare(model, u_val, y_val):
    """The protocol's comparison through the public call: the raw validation part, its
    operating point fitted with the least-squares initial state."""
    return model.compare(u_val, y_val, offset="estimate")


def score(model, u_val, y_val) -> float:
    """The protocol's fit (:func:`compare`)."""
    return compare(model, u_val, y_val).fit


def score_raw(model, u_val, y_val) -> float:
    """The model with its own offset on the raw validation data (NaN without an offset)."""
    if not model.structure.offset:
        return float("nan")
    return model.compare(u_val, y_val, offset="model").fit


def fmt(values) -> str:
    v = np.asarray(values, float)
    if np.all(np.isnan(v)):
        return "—"
    if v.size == 1:
        return f"{v[0]:.1f}"
    med, lo, hi = np.nanmedian(v), np.nanmin(v), np.nanmax(v)
    return f"{med:.1f} [{lo:.1f}, {hi:.1f}]"


def row(records, name: str, n: int, d: int, level: int, native: bool,
        failures: list[str]) -> list[str]:
    """The cells of one row of the table: record ``name``, order ``n``, delay ``d``,
    ``level`` % spikes, seeds :data:`SEEDS`; a failed identify is appended to ``failures``."""
    est, val = records[name]
    arx, ident, raw = [], [], []
    for seed in SEEDS:
        y_c = contaminate(est.y, level, seed)
        th = ls_arx(est.u - est.u.mean(), y_c - y_c.mean(), n, d)
        arx.append(score(robustid.Model(esr.Structure(n, delay=d), th), val.u, val.y))
        try:
            model, native = run_identify(est.u, y_c, n, d, seed, native)
            ident.append(score(model, val.u, val.y))
            raw.append(score_raw(model, val.u, val.y))
        except Exception:  # reported under the table, not hidden
            last = traceback.format_exc().strip().splitlines()[-1]
            failures.append(f"{SHORT[name]} order {n} delay {d} {level}% seed {seed}: {last}")
            ident.append(np.nan)
            raw.append(np.nan)
    peer = PEERS.get((name, n)) if level == 0 else None
    peers = ["—"] * 3 if peer is None else [f"{p:.1f}" for p in peer]
    return [SHORT[name], str(n), str(d), str(level), fmt(arx), fmt(ident), fmt(raw), *peers]


def table(records, native: bool) -> tuple[list[str], int]:
    lines = [
        "| data set | order | delay | spikes % | LS ARX | robustid identify "
        "| identify, the model's offset | peers: LS ARX | SIPPY OE | N4SID |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    failures = []
    for name, n, d in CONFIGS:
        for level in LEVELS:
            cells = row(records, name, n, d, level, native, failures)
            lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(
        f"identify exceptions: {len(failures)} of {len(CONFIGS) * len(LEVELS) * len(SEEDS)} runs."
    )
    lines += [f"* FAILED {f}" for f in failures]
    return lines, len(failures)


# The further shared records (../shared/data/daisy/README.md): label, file, columns,
# orders (several: the best clean validation fit among them, as the README's "best order
# of each"), the delays the README lists (one row each), and the README's clean-data
# peers (LS ARX, SIPPY, N4SID, best).
CORPUS = [
    ("ballbeam", "ballbeam", {"u": 0, "y": 1}, range(1, 11), (1,), (84.3, 79.9, 85.1, 85.1)),
    ("CD arm u1 → y1", "CD_player_arm", {"u": 0, "y": 2}, (7,), (1,), (68.7, 70.3, 69.0, 70.3)),
    ("CD arm u2 → y2", "CD_player_arm", {"u": 1, "y": 3}, (5,), (1,), (78.5, 81.9, 81.0, 81.9)),
    ("thermic wall (2 inputs)", "thermic_res_wall", {"u": [0, 1], "y": 2}, (4,), (1, 0),
     (70.6, 75.2, 84.4, 84.4)),
    ("CD arm 2 inputs → 2 outputs", "CD_player_arm", {"u": [0, 1], "y": [2, 3]}, (5,), (0,),
     (None, None, (70.8, 80.4), (70.8, 80.4))),
]
CORPUS_LEVELS = (0, 15, 30)


def corpus(data_dir: Path) -> tuple[list[str], int]:
    """The table of the further shared records, robustid beside the README's peers."""
    lines = [
        "| record | order | delay | LS ARX, clean | robustid, clean | 15 % spikes | "
        "30 % spikes | peers: LS ARX | SIPPY | N4SID | best peer |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    failures, notes = [], []
    runs = [(row, d) for row in CORPUS for d in row[4]]
    for (label, file, columns, orders, _, peers), d in runs:
        peer = ["—" if p is None else " / ".join(f"{v:.1f}" for v in np.atleast_1d(p))
                for p in peers]
        path = data_dir / f"{file}.dat"
        if not path.is_file():
            notes.append(f"{label}: no {path.name} in {data_dir}")
            continue
        est, val = robustid.load_daisy(path, columns=columns).split(2 / 3)
        if est.y.ndim > 1:
            cells = _fits_ss(label, est, val, orders[0], d, failures)
            lines.append(f"| {label} | {orders[0]} | {d} | " + " | ".join(cells + peer) + " |")
            notes.append(f"{label}: the state-space family, identify(u, y, {orders[0]}, "
                         f"delay={d}, model=\"ss\") (delay 0: D estimated, as the README's "
                         "N4SID), scored per output on the mean-removed validation part "
                         "(one initial state shared by the outputs); each cell y1 / y2")
            continue
        dim_u = est.u.reshape(est.y.size, -1).shape[1]
        arx = {n: score(robustid.Model(esr.Structure(n, dim_u, d), ls_arx(
            est.u - est.u.mean(0), est.y - est.y.mean(), n, d)), val.u, val.y) for n in orders}
        several = len(orders) > 1  # the best clean order first, then its spikes
        fits = {n: _fits(label, est, val, n, d, (0,) if several else CORPUS_LEVELS, failures)
                for n in orders}
        clean = {n: fits[n].get(0, [np.nan])[0] for n in orders}
        best = max(orders, key=lambda n: -np.inf if np.isnan(clean[n]) else clean[n])
        if several:
            fits[best].update(_fits(label, est, val, best, d, CORPUS_LEVELS[1:], failures))
            notes.append(f"{label}: orders {orders[0]}–{orders[-1]} tried, the best clean "
                         f"fit at order {best} (" + ", ".join(
                             f"{n}: {clean[n]:.1f}" for n in orders) + ")")
        cells = [fmt([arx[best]])] + [fmt(fits[best].get(lv, [np.nan]))
                                      for lv in CORPUS_LEVELS]
        lines.append(f"| {label} | {best} | {d} | " + " | ".join(cells + peer) + " |")
    lines.append("")
    lines += [f"* {note}" for note in notes]
    lines.append(f"* identify exceptions: {len(failures)}.")
    lines += [f"* FAILED {f}" for f in failures]
    return lines, len(failures)


def _fits(label, est, val, n, d, levels, failures) -> dict[int, list[float]]:
    """Validation fits of identify at order ``n`` per spike level (seeds 0–4; one seed
    for clean data); a failure is appended to ``failures``."""
    fits: dict[int, list[float]] = {}
    for level in levels:
        for seed in SEEDS if level else SEEDS[:1]:
            try:
                model, _ = run_identify(est.u, contaminate(est.y, level, seed), n, d, seed, True)
                fits.setdefault(level, []).append(score(model, val.u, val.y))
            except Exception:  # reported under the table, not hidden
                last = traceback.format_exc().strip().splitlines()[-1]
                failures.append(f"{label} order {n} {level}% seed {seed}: {last}")
    return fits


def score_ss(model, u_val, y_val) -> np.ndarray:
    """Per-output fit of a state-space model's dynamics on the mean-removed validation
    part (the README's N4SID score; one initial state shared by the outputs)."""
    from robustid.subspace import StateSpaceModel

    dev = StateSpaceModel(model.A, model.B, model.C, model.D, model.K, model.Lam,
                          dt=model.dt, delay=model.delay)
    return dev.compare(u_val - u_val.mean(axis=0), y_val - y_val.mean(axis=0)).fit


def _fits_ss(label, est, val, n, d, failures) -> list[str]:
    """The cells of a several-output row: no LS ARX (one output per equation), then
    identify(model="ss") clean and with spikes in each output (seeds 0–4), each cell
    ``y1 / y2``."""
    p = est.y.shape[1]
    cells = ["—"]
    for level in CORPUS_LEVELS:
        fits = []
        for seed in SEEDS if level else SEEDS[:1]:
            y_c = np.column_stack([contaminate(est.y[:, j], level, 100 * seed + j)
                                   for j in range(p)])
            try:
                model = robustid.identify(est.u, y_c, n, delay=d, model="ss")
                fits.append(score_ss(model, val.u, val.y))
            except Exception:  # reported under the table, not hidden
                last = traceback.format_exc().strip().splitlines()[-1]
                failures.append(f"{label} order {n} {level}% seed {seed}: {last}")
                fits.append(np.full(p, np.nan))
        cells.append(" / ".join(fmt(np.asarray(fits)[:, j]) for j in range(p)))
    return cells


AUTO_ORDERS = range(1, 11)


def auto_records():
    """``(label, file, columns, delays)`` of every single-output shared record: the two
    records of the table and :data:`CORPUS`'s, each with the README's delays and 0."""
    table = [(SHORT[name], name, None, (d,)) for name, d in
             {name: d for name, _, d in CONFIGS}.items()]
    table += [(label, file, columns, delays) for label, file, columns, _, delays, _ in CORPUS
              if np.ndim(columns["y"]) == 0]
    return [(label, file, columns, tuple(sorted({0, *delays}))) for label, file, columns,
            delays in table]


def _auto_fit(u, y, order, delay, seed):
    """The protocol's fit of identify at a fixed or automatic structure: (fit, structure)
    or (NaN, the exception's last line)."""
    try:
        model = robustid.identify(u, y, order, delay=delay, offset=True, random_state=seed)
    except Exception:  # reported in the table, not hidden
        return math.nan, traceback.format_exc().strip().splitlines()[-1]
    return model, model.structure


def auto(data_dir: Path, seed: int = 0, records=None,
         levels=CORPUS_LEVELS) -> tuple[list[str], int]:
    """``identify(u, y, "auto", delay="auto")`` against the best fixed structure (orders
    :data:`AUTO_ORDERS`, the README's delays and 0) per record (``records``: only these
    labels) and spike level (``levels``, %)."""
    lines = [
        "| record | spikes % | auto (order, delay) | auto fit | best fixed (order, delay) "
        "| best fixed fit | gap | best fixed, orders 1–8 | its fit | gap |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    failures = []
    for label, file, columns, delays in auto_records():
        if records and label not in records:
            continue
        est, val = robustid.load_daisy(data_dir / f"{file}.dat", columns=columns).split(2 / 3)
        for level in levels:
            y_c = contaminate(est.y, level, seed)
            fixed = {}
            for n, d in itertools.product(AUTO_ORDERS, delays):
                model, what = _auto_fit(est.u, y_c, n, d, seed)
                if isinstance(model, float):
                    failures.append(f"{label} order {n} delay {d} {level}%: {what}")
                    continue
                fixed[n, d] = score(model, val.u, val.y)
            model, what = _auto_fit(est.u, y_c, "auto", "auto", seed)
            if isinstance(model, float):
                failures.append(f"{label} auto {level}%: {what}")
                chosen, fit = "—", math.nan
            else:
                chosen = f"({what.order}, {_delay_label(what.delay)})"
                fit = score(model, val.u, val.y)
            cells = [f"| {label} | {level} | {chosen} | {fit:.1f} "]
            for orders in (AUTO_ORDERS, ORDERS):  # every order tried; auto's candidates
                (bn, bd), best = max(((k, f) for k, f in fixed.items() if k[0] in orders),
                                     key=lambda kv: kv[1])
                cells.append(f" ({bn}, {bd}) | {best:.1f} | {best - fit:.1f} ")
            lines.append("|".join(cells) + "|")
            print(lines[-1], file=sys.stderr)
    lines.append("")
    lines.append(f"* seed {seed}; identify exceptions: {len(failures)}.")
    lines += [f"* FAILED {f}" for f in failures]
    return lines, len(failures)


def _delay_label(delay) -> str:
    """One delay, or the per-input delays joined by "/"."""
    d = np.atleast_1d(delay)
    return str(int(d[0])) if d.size == 1 else "/".join(str(int(v)) for v in d)


def corpus_header() -> list[str]:
    return [
        f"robustid {robustid.__version__}; the further shared DaISy records, the same "
        "protocol: 2/3 estimation (raw, with an offset), 1/3 validation, scored by "
        'model.compare(u, y, offset="estimate").fit; spikes: median [min, max] over seeds '
        f"{SEEDS.start}–{SEEDS.stop - 1}. LS ARX: least squares on the mean-removed "
        "estimation data with robustid's order and delay, computed here. Peers: the "
        "clean-data fits measured by the same protocol on the mean-removed estimation "
        "part (the project's data README) for least-squares ARX, SIPPY's output-error "
        "model and N4SID (nfoursid), each at the same order (ballbeam: each at its best "
        "order; SIPPY's ARMAX reaches 83.6 there). "
        "The thermic wall responds within the sample (the README lists delay 0 or 1; "
        "delay 0 is a direct feedthrough b0, as N4SID's D: its 84.4 uses D, 70.2 "
        "without): both rows. A failed run counts as NaN (left out of the median).",
        "",
    ]


def header(records, native: bool) -> list[str]:
    (de, dv), (he, hv) = records["dryer"], records["heating_system"]
    mode = (
        "identify(u, y, order, delay=nk, offset=True) on the raw data"
        if native
        else "identify does not support delay yet: identify(u - mean, y - mean, order) "
        "with delay 1 (the dead time is left to the numerator)"
    )
    return [
        f"robustid {robustid.__version__}; DaISy dryer (96-006: {len(de)} + {len(dv)} samples) "
        f"and heating_system (99-001: {len(he)} + {len(hv)} samples).",
        f"identify: {mode}.",
        "Validation fit, % (MATLAB NRMSE of the free-run simulation on the raw validation "
        'part, model.compare(u, y, offset="estimate"): initial state and the part\'s '
        "operating point by least squares): median [min, max] over seeds "
        f"{SEEDS.start}–{SEEDS.stop - 1}. Spikes: mean ± {SPIKE_SD:g} sd of the "
        "estimation y, random sign. LS ARX: least squares on the mean-removed estimation "
        "data with the known delay, computed here; peers: clean-data figures of the same "
        "protocol measured with numpy, SIPPY and nfoursid (with 15–30 % spikes every peer "
        "collapses to fits of −23 to 58 %). The model's offset: offset=\"model\", the "
        "operating point estimated on the estimation part carried over. A failed run counts "
        "as NaN (left out of the median).",
        "",
    ]


def sweep(records, native: bool) -> tuple[list[str], int]:
    failures = []
    fits: dict[tuple, list[float]] = {}
    runs = nonfinite = 0
    done: dict[tuple, tuple] = {}  # without delay support, the delay changes nothing
    for name, orders in SWEEP_ORDERS.items():
        est, val = records[name]
        for n in orders:
            t0 = time.perf_counter()
            for d in SWEEP_DELAYS:
                for level in LEVELS:
                    for seed in SEEDS:
                        runs += 1
                        key = (name, n, level, seed) + ((d,) if native else ())
                        if key not in done:
                            y_c = contaminate(est.y, level, seed)
                            try:
                                model, native = run_identify(est.u, y_c, n, d, seed, native)
                                done[key] = (score(model, val.u, val.y), None)
                            except Exception:
                                last = traceback.format_exc().strip().splitlines()[-1]
                                done[key] = (None, last)
                        f, err = done[key]
                        if err is not None:
                            failures.append(
                                (f"{SHORT[name]} order {n} delay {d} {level}% seed {seed}", err)
                            )
                            continue
                        nonfinite += not np.isfinite(f)
                        fits.setdefault((name, n, d, level), []).append(f)
            print(f"  {name} order {n}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    lines = [
        f"Sweep: {runs} identify runs (dryer orders 1–8, heating orders 1–6, delays 1–4, "
        f"spikes {', '.join(map(str, LEVELS))} %, seeds {SEEDS.start}–{SEEDS.stop - 1})"
        + ("" if native else "; the delay is not passed to identify, so the runs repeat")
        + f"; exceptions: {len(failures)}; non-finite validation fits: {nonfinite}.",
        "",
    ]
    if failures:
        lines.append("| exception (last line of the traceback) | runs | data set: orders |")
        lines.append("|---|---|---|")
        by_error: dict[str, list[str]] = {}
        for where, err in failures:
            by_error.setdefault(err, []).append(where)
        for err, where in sorted(by_error.items(), key=lambda kv: -len(kv[1])):
            orders = sorted({(w.split()[0], int(w.split()[2])) for w in where})
            summary = ", ".join(
                f"{ds}: {'/'.join(str(o) for d2, o in orders if d2 == ds)}"
                for ds in dict.fromkeys(d2 for d2, _ in orders)
            )
            lines.append(f"| `{err}` | {len(where)} | {summary} |")
        lines.append("")
        lines += [f"* FAILED {where}: {err}" for where, err in failures]
        lines.append("")
    cols = [(d, level) for level in (0, 30) for d in SWEEP_DELAYS]
    lines.append(
        "| data set | order | " + " | ".join(f"d={d}, {level} %" for d, level in cols) + " |"
    )
    lines.append("|---|---|" + "---|" * len(cols))
    for name, orders in SWEEP_ORDERS.items():
        for n in orders:
            cells = [
                fmt([np.median(fits[name, n, d, lv])]) if (name, n, d, lv) in fits else "—"
                for d, lv in cols
            ]
            lines.append(f"| {SHORT[name]} | {n} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("Cells: median validation fit (%) over the seeds that ran; —: none ran.")
    return lines, len(failures)


# --full-sweep (issue 23): every shared record (label, file, columns, the README's
# delays), orders 1–10, those delays and 0, both families (the transfer-function family
# where the record has one output), spikes 0/15/30 %, seed 0 (--seeds) per level.
FULL_RECORDS = [
    ("dryer", "dryer", {"u": 0, "y": 1}, (3,)),
    ("heating", "heating_system", {"u": 1, "y": 2}, (2,)),
    ("ballbeam", "ballbeam", {"u": 0, "y": 1}, (1,)),
    ("CD arm u1 → y1", "CD_player_arm", {"u": 0, "y": 2}, (1,)),
    ("CD arm u2 → y2", "CD_player_arm", {"u": 1, "y": 3}, (1,)),
    ("CD arm 2 → 2", "CD_player_arm", {"u": [0, 1], "y": [2, 3]}, (1,)),
    ("thermic wall", "thermic_res_wall", {"u": [0, 1], "y": 2}, (0, 1)),
]
FULL_ORDERS = range(1, 11)
FULL_SEED = 0


def _contaminate_outputs(y: np.ndarray, level: int, seed: int) -> np.ndarray:
    """:func:`contaminate` per output column (seed ``100 seed + j`` for output ``j``)."""
    if y.ndim == 1:
        return contaminate(y, level, seed)
    return np.column_stack([contaminate(y[:, j], level, 100 * seed + j)
                            for j in range(y.shape[1])])


def full_sweep(data_dir: Path, records=None, levels=CORPUS_LEVELS,
               seeds=(FULL_SEED,), families=("tf", "ss")) -> tuple[list[str], int]:
    """Every run of :data:`FULL_RECORDS` (or the labels ``records``) × :data:`FULL_ORDERS`
    × (the README's delays and 0) × families × ``levels`` × ``seeds`` (the spikes and
    ``random_state``; default :data:`FULL_SEED`), of ``families`` (``"tf"`` only where
    the record has one output):
    the exceptions (a ``ValueError`` counted apart as "refused with a clear error"),
    each with the last line of its traceback, the non-finite validation fits and the
    runs that warned :class:`~robustid.NoFitWarning`."""
    failures, refused, nofit = [], [], []
    runs = nonfinite = 0
    for label, file, columns, delays in FULL_RECORDS:
        if records is not None and label not in records:
            continue
        est, val = robustid.load_daisy(data_dir / f"{file}.dat", columns=columns).split(2 / 3)
        fitted = [f for f in families if f == "ss" or est.y.ndim == 1]
        for n in FULL_ORDERS:
            t0 = time.perf_counter()
            for d in sorted({0, *delays}):
                for family in fitted:
                    for level, seed in itertools.product(levels, seeds):
                        runs += 1
                        where = f"{label} order {n} delay {d} {family} {level}% seed {seed}"
                        y_c = _contaminate_outputs(est.y, level, seed)
                        try:
                            with warnings.catch_warnings(record=True) as caught:
                                warnings.simplefilter("always")
                                model = robustid.identify(est.u, y_c, n, delay=d,
                                                          model=family, random_state=seed)
                            nofit += [(where, str(w.message).split(":")[0]) for w in caught
                                      if issubclass(w.category, robustid.NoFitWarning)]
                            fit = (score(model, val.u, val.y) if family == "tf"
                                   else score_ss(model, val.u, val.y))
                        except ValueError:
                            refused.append((where, traceback.format_exc().strip()
                                            .splitlines()[-1]))
                            continue
                        except Exception:
                            failures.append((where, traceback.format_exc().strip()
                                             .splitlines()[-1]))
                            continue
                        nonfinite += not np.all(np.isfinite(fit))
            print(f"  {label} order {n}: {time.perf_counter() - t0:.1f} s", file=sys.stderr,
                  flush=True)
    labels = [r[0] for r in FULL_RECORDS if records is None or r[0] in records]
    lines = [
        f"Full sweep: {runs} identify runs ({', '.join(labels)}; "
        f"orders {FULL_ORDERS.start}–{FULL_ORDERS.stop - 1}; the README's delays and 0; "
        f"model={' and '.join(map(repr, families))} (\"tf\": one output); "
        f"spikes {', '.join(map(str, levels))} %; "
        f"seeds {', '.join(map(str, seeds))}): exceptions {len(failures)}, refused with a "
        f"clear ValueError "
        f"{len(refused)}, non-finite validation fits {nonfinite}, runs with a NoFitWarning "
        f"{len(nofit)}.",
        "",
    ]
    lines += [f"* FAILED {where}: {err}" for where, err in failures]
    lines += [f"* REFUSED {where}: {err}" for where, err in refused]
    lines += [f"* NO FIT {where}: {msg}" for where, msg in nofit]
    return lines, len(failures)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", action="store_true", help="orders × delays × levels × seeds")
    parser.add_argument("--corpus", action="store_true",
                        help="the further shared records (ballbeam, CD arm, thermic wall)")
    parser.add_argument("--auto", action="store_true",
                        help='identify("auto", delay="auto") against the best fixed order')
    parser.add_argument("--full-sweep", action="store_true",
                        help="every shared record, orders 1-10, both families (issue 23)")
    parser.add_argument("--records", nargs="+",
                        help="--full-sweep, --auto: only these labels")
    parser.add_argument("--levels", nargs="+", type=int, default=list(CORPUS_LEVELS),
                        help="--full-sweep, --auto: spike levels, %% (default 0 15 30)")
    parser.add_argument("--seeds", nargs="+", type=int, default=[FULL_SEED],
                        help="--full-sweep: seeds of the spikes (default 0)")
    parser.add_argument("--families", nargs="+", choices=("tf", "ss"), default=["tf", "ss"],
                        help="--full-sweep: the families fitted (default both)")
    parser.add_argument("--out", type=Path, help="also write the table (markdown) here")
    parser.add_argument("--data", type=Path, default=DATA, help=f"DaISy files (default {DATA})")
    args = parser.parse_args(argv)
    if not all((args.data / f"{n}.dat").is_file() for n in ("dryer", "heating_system")):
        print(
            f"no DaISy records in {args.data} (dryer.dat, heating_system.dat): nothing to "
            "do. robustid.fetch_daisy('dryer') and fetch_daisy('heating_system') download "
            "them; pass the folder with --data."
        )
        return 0
    print(f"robustid imported from {Path(robustid.__file__).parent}", file=sys.stderr)
    t0 = time.perf_counter()
    if args.full_sweep:
        head, (lines, errors) = [], full_sweep(args.data, args.records, args.levels,
                                                   args.seeds, args.families)
    elif args.corpus:
        head, (lines, errors) = corpus_header(), corpus(args.data)
    elif args.auto:
        head, (lines, errors) = [
            f"robustid {robustid.__version__}; identify(u, y, \"auto\", delay=\"auto\") "
            "against the best fixed structure (orders 1–10, the README's delays and 0; "
            "and among auto's candidate orders 1–8), the protocol's validation fit, %; "
            "gap: best fixed − auto.", ""], auto(args.data, records=args.records,
                                                    levels=args.levels)
    else:
        records = load(args.data)
        native = identify_supports_delay()
        lines, errors = sweep(records, native) if args.sweep else table(records, native)
        head = header(records, native)
    text = "\n".join(head + lines) + "\n"
    print(text, end="")
    print(f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    if args.out is not None:
        args.out.write_text(text, encoding="utf-8")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
