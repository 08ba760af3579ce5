"""The paper's study as data (:mod:`.study`), its constants (:mod:`.constants`), its
figures (:mod:`.figures`) and its report (:mod:`.report`)."""

from . import constants, figures, report, study

__all__ = ["constants", "figures", "report", "study"]
