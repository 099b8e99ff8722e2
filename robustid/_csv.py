"""The CSV files of the ``robustid`` console script (:mod:`robustid.cli`): the separator
and decimal mark of spreadsheet exports, the named columns checked numeric, the time
column as the index. pandas is imported on first use, so ``robustid --help`` stays fast."""

from __future__ import annotations

__all__ = ["read_csv", "read_table"]


def read_csv(path: str, wanted: list[str], columns: list[str]):
    """The whole CSV file, read with the separator and decimal mark that find the most of
    the ``wanted`` columns, numeric ones for the data ``columns``."""
    import pandas as pd

    best, error = None, None
    # the separators and decimal marks of spreadsheet exports (a decimal comma needs ';')
    for sep, decimal in ((",", "."), (";", "."), (";", ","), ("\t", "."), ("\t", ",")):
        try:
            read = pd.read_csv(path, sep=sep, decimal=decimal, skipinitialspace=True)
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            error = error or exc
            continue
        read.columns = [str(c).strip() for c in read.columns]
        present = [c for c in wanted if c in read.columns]
        numeric = sum(pd.api.types.is_numeric_dtype(read[c]) for c in columns if c in present)
        score = (len(present), numeric)
        if best is None or score > best[0]:  # the first that finds the most, numeric
            best = (score, read)
        if score == (len(wanted), len(columns)):
            break
    if best is None:
        raise ValueError(f"{path}: not a readable CSV file ({error})")
    return best[1]


def read_table(path: str, columns: list[str], time_column: str | None):
    """The named columns of a CSV file with a header (empty cells: NaN), indexed by the
    time column when one is named (seconds, integer sample numbers with ``--dt``, or
    dates: :mod:`robustid.data._record`); comma, semicolon or tab separated, with a decimal
    point or (semicolon or tab) a decimal comma."""
    import numpy as np
    import pandas as pd

    wanted = columns + ([time_column] if time_column else [])
    duplicated = sorted({c for c in wanted if wanted.count(c) > 1})
    if duplicated:
        raise ValueError(f"column {duplicated[0]!r} is named twice")
    table = read_csv(path, wanted, columns)
    absent = [c for c in wanted if c not in table.columns]
    if absent:
        raise ValueError(
            f"{path}: no column {absent[0]!r} in the header {list(table.columns)}"
        )
    if table.shape[0] == 0:
        raise ValueError(f"{path} has no data rows")
    if time_column:
        t = table[time_column]
        if t.isna().any():
            row = int(np.flatnonzero(t.isna().to_numpy())[0])
            raise ValueError(f"{path}: the time column {time_column!r} is empty in data row "
                             f"{row + 1}")
        if pd.api.types.is_numeric_dtype(t):  # seconds, or sample numbers with --dt
            table.index = pd.Index(t.to_numpy())
        else:
            try:
                table.index = pd.to_datetime(t)
            except (ValueError, TypeError) as exc:
                raise ValueError(f"{path}: the time column {time_column!r} holds neither "
                                 f"seconds nor dates ({exc})") from None
    for c in columns:
        if not pd.api.types.is_numeric_dtype(table[c]):
            values = pd.to_numeric(table[c], errors="coerce")
            row = int(np.flatnonzero(values.isna() & table[c].notna())[0])
            raise ValueError(f"{path}: column {c!r} holds a non-numeric value "
                             f"{table[c].iloc[row]!r} in data row {row + 1}")
    return table[columns]
