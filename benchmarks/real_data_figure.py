"""The figure and the table of the documentation's *Real data* page (``docs/real_data.rst``).

Both need the DaISy records, which the documentation build cannot rely on, so their output
is committed:

* ``docs/_static/real_data_fit.png``: the validation fit of ``robustid.identify`` on the
  DaISy dryer (order 2, delay 3) and heating_system (order 3, delay 2) records, fitted on
  the raw estimation part (first 2/3) clean and with 15 % spikes (seed 0, the spikes of
  ``benchmarks/real_data.py``), shown as the raw validation output (last 1/3) against the
  model's free-run simulation, scored as ``real_data.py`` does
  (``model.compare(u, y, offset="estimate")``);
* ``docs/_static/real_data_table.rst``: the markdown table that ``real_data.py --out``
  wrote to ``docs/_static/real_data.md``, converted to an RST list-table (and
  ``real_data_table_corpus.rst`` from ``real_data.py --corpus``'s ``real_data_corpus.md``,
  ``real_data_table_auto.rst`` from ``real_data.py --auto``'s ``real_data_auto.md``).

Usage::

    PYTHONPATH=$PWD python benchmarks/real_data_figure.py [--data DIR]
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import real_data  # noqa: E402  (the protocol: split, spikes, scoring)

import robustid  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
STATIC = ROOT / "docs" / "_static"
CASES = [("dryer", 2, 3, "dryer (DaISy 96-006), order 2, delay 3"),
         ("heating_system", 3, 2, "heating system (DaISy 99-001), order 3, delay 2")]
SPIKES = 15
SEED = 0


def markdown_to_rst(md: str) -> str:
    """The first markdown table of ``md`` as an RST list-table; other lines as paragraphs."""
    out, rows, done = [], [], False
    for line in md.splitlines():
        if line.startswith("|") and not done:
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if not all(set(c) <= set("-:") for c in cells):
                rows.append(cells)
            continue
        if rows and not done:
            done = True
            out += [".. list-table::", "   :header-rows: 1", "   :class: real-data-table", ""]
            for row in rows:
                out.append("   * - " + (row[0] or "\\ "))
                out += ["     - " + (c or "\\ ") for c in row[1:]]
            out.append("")
        if line.startswith("* "):
            out.append(line)
        elif line.strip():
            out += [line, ""]
    return "\n".join(out).rstrip() + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=real_data.DATA)
    args = parser.parse_args(argv)
    for stem in ("real_data", "real_data_corpus", "real_data_auto"):  # and --corpus, --auto
        md, rst = STATIC / f"{stem}.md", STATIC / f"{stem.replace('data', 'data_table', 1)}.rst"
        if md.is_file():
            rst.write_text(markdown_to_rst(md.read_text()), "utf-8")
            print(f"wrote {rst}")
    if not all((args.data / f"{n}.dat").is_file() for n, *_ in CASES):
        print(f"no DaISy records in {args.data}: no figure (robustid.fetch_daisy downloads them)")
        return 0
    records = real_data.load(args.data)
    fig, axes = plt.subplots(len(CASES), 1, figsize=(8.0, 6.0), layout="constrained")
    for ax, (name, n, d, title) in zip(axes, CASES, strict=True):
        est, val = records[name]
        t = np.arange(val.y.size)
        ax.plot(t, val.y, color="0.2", lw=1.6, label="validation output")
        for level, style in ((0, "-"), (SPIKES, "--")):
            y_fit = real_data.contaminate(est.y, level, SEED)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                res = robustid.identify(est.u, y_fit, n, delay=d, offset=True, random_state=SEED)
            cmp = real_data.compare(res, val.u, val.y)
            label = "clean estimation data" if level == 0 else f"{level} % spikes (±10 sd)"
            ax.plot(t, cmp.y_hat, style, lw=1.1, label=f"identify, {label}: fit {cmp.fit:.1f} %")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("validation sample")
        ax.set_ylabel("y")
        ax.legend(fontsize="small", loc="best")
        ax.grid(alpha=0.3)
    out = STATIC / "real_data_fit.png"
    fig.savefig(out, dpi=100)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
