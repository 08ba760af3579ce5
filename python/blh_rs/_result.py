"""One result protocol for every result type, in the way of scipy's ``OdeResult``:
``status`` (0 is ok; the codes are :data:`STATUS_NAMES`), ``ok`` and ``messages``.

Results of many items (an ensemble, a batch fit, driven models) carry a status and a
message per item: ``status`` (n,), ``ok`` (n,) and ``messages`` (n strings). Results of one
item carry one ``status`` and one ``message``; their ``ok`` is a bool and ``messages`` the
list of that one message. ``status_summary()`` counts the items by status name.
"""

from __future__ import annotations

import numpy as np

from . import _core

__all__ = ["STATUS_NAMES", "ItemResults", "SingleResult"]

#: Meaning of the status codes (every result's ``status`` uses them).
STATUS_NAMES: dict[int, str] = dict(_core.STATUS_NAMES)

#: The code of each status name.
STATUS_CODES: dict[str, int] = {name: code for code, name in STATUS_NAMES.items()}


def _summary(status) -> dict[str, int]:
    codes, counts = np.unique(np.asarray(status, dtype=np.int64), return_counts=True)
    return {STATUS_NAMES.get(int(c), str(int(c))): int(k) for c, k in zip(codes, counts)}


class ItemResults:
    """The protocol for results of many items (fields ``status`` (n,) and ``messages``)."""

    status: np.ndarray
    messages: list

    @property
    def ok(self) -> np.ndarray:
        """Boolean mask of the items whose status is ok."""
        return np.asarray(self.status) == 0

    def status_summary(self) -> dict[str, int]:
        """How many items have each status, by name (``{"ok": 1998, "fit": 2}``)."""
        return _summary(self.status)


class SingleResult:
    """The protocol for results of one item (fields ``status`` and ``message``)."""

    status: int
    message: str

    @property
    def ok(self) -> bool:
        """True if the status is ok."""
        return int(self.status) == 0

    @property
    def messages(self) -> list[str]:
        """The message, as a list of one (so every result has ``messages``)."""
        return [self.message]

    def status_summary(self) -> dict[str, int]:
        """``{name: 1}`` for this result's status."""
        return _summary([self.status])
