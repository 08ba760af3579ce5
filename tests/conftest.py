import pathlib

import pytest

import blh_rs

# pytest must exercise the installed package, never the source tree
_SRC = pathlib.Path(__file__).resolve().parents[1] / "python"
assert not pathlib.Path(blh_rs.__file__).resolve().is_relative_to(_SRC), (
    f"blh_rs imported from the source tree ({blh_rs.__file__}); install it first (pip install .)"
)


@pytest.fixture(scope="session")
def reference_record():
    return blh_rs.simulate(blh_rs.BLHParams(), blh_rs.SweptSine.paper())
