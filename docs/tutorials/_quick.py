"""Sizes of the tutorials: full by default, small with BLH_DOCS_QUICK=1 (the CI build)."""

import os

QUICK = os.environ.get("BLH_DOCS_QUICK", "0") == "1"


def size(full: int, quick: int) -> int:
    return quick if QUICK else full
