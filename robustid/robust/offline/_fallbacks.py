"""The fallbacks of the offline start (:func:`~robustid.robust.offline.initial_guess`) as
data: a :class:`Fallback` record for each step that left its default path, the
:attr:`~robustid.robust.offline.InitialGuess.method` label's words for it
(:attr:`Fallback.note`) and the warnings the public function issues for them
(:func:`fallback_warnings`).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Fallback", "fallback_warnings"]

#: How each stage's fallback reads in :attr:`InitialGuess.method`.
_NOTES = {
    "screen": "{reason}: {by}",
    "regression": "{replaced} {reason}",
    "candidates": "{replaced} fit {reason}",
    "refit": "{by}",
    "2sls": "{replaced} skipped ({reason})",
}


@dataclass(frozen=True)
class Fallback:
    """A step of :func:`initial_guess` that left its default path: at ``stage``, what the
    default would have used (``replaced``), what was used instead (``by``), and why.

    The stages, in the order of the steps of
    :mod:`robustid.robust.offline.start`: ``"screen"`` (the gross pre-screen
    relaxed), ``"regression"`` (a regression method that failed, ``by`` the one used),
    ``"candidates"`` (the robust fit replaced by 2SLS or least squares on all screened
    rows, whose cleaner accepts clearly more samples), ``"refit"`` (the refit's 2SLS on
    the cleaned signal, the unflagged rows being rank deficient) and ``"2sls"`` (the
    refit's 2SLS skipped).

    Examples
    --------
    >>> f = Fallback("regression", "lts", "mm", "found no nonsingular subset")
    >>> f.note
    'lts found no nonsingular subset'
    """

    stage: str
    replaced: str
    by: str
    reason: str

    def __post_init__(self):
        if self.stage not in _NOTES:
            raise ValueError(f"stage must be one of {tuple(_NOTES)}, got {self.stage!r}")

    @property
    def note(self) -> str:
        """The fallback in the words of :attr:`InitialGuess.method`."""
        return _NOTES[self.stage].format(replaced=self.replaced, by=self.by,
                                         reason=self.reason)


def fallback_warnings(fallbacks) -> list[str]:
    """The ``UserWarning`` messages of :func:`initial_guess` for ``fallbacks`` (a tuple of
    :class:`Fallback`), in their order: one for the relaxed pre-screen, one for the
    regression methods replaced (all of them), one for a skipped 2SLS step; the other
    fallbacks are only in :attr:`InitialGuess.method`.

    Examples
    --------
    >>> fallback_warnings([Fallback("regression", "lts", "mm", "found no nonsingular subset"),
    ...                    Fallback("refit", "2SLS on the unflagged rows",
    ...                             "2SLS on the cleaned signal", "rank deficient")])
    ['initial_guess: lts found no nonsingular subset; used mm']
    """
    messages = []
    regressions = [f for f in fallbacks if f.stage == "regression"]
    for f in fallbacks:
        if f.stage == "screen":
            messages.append(
                f"initial_guess: too few usable ARX rows free of gross outliers; {f.by}")
        elif f.stage == "regression" and f is regressions[0]:
            messages.append(f"initial_guess: {'; '.join(r.note for r in regressions)}; "
                            f"used {f.by}")
        elif f.stage == "2sls":
            messages.append("initial_guess: the 2SLS step was skipped: its instruments or "
                            "regressors are rank deficient on the rows kept")
    return messages
