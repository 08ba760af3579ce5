import pathlib
import signal
import warnings

import blh_rs
import pytest

# pytest must exercise the installed package, never the source tree
_SRC = pathlib.Path(__file__).resolve().parents[1] / "python"
assert not pathlib.Path(blh_rs.__file__).resolve().is_relative_to(_SRC), (
    f"blh_rs imported from the source tree ({blh_rs.__file__}); install it first (pip install .)"
)


@pytest.fixture(scope="session")
def reference_record():
    return blh_rs.simulate(blh_rs.BLHParams(), blh_rs.SweptSine.paper())


@pytest.fixture
def default_sigint():
    """Python's own SIGINT handler for the test (restored afterwards). A shell without job
    control starts background jobs (`cmd &` in a script) with SIGINT ignored, and the
    ignored disposition is inherited across exec; Ctrl-C tests would then test nothing.
    The warning says when that was the case."""
    old = signal.getsignal(signal.SIGINT)
    if old is not signal.default_int_handler:
        warnings.warn(
            f"SIGINT disposition on entry was {old!r}; the test installs Python's default handler", stacklevel=2
        )
    signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)
