"""One BLAS thread while the Rust core's threads run.

The study's BLAS work is small (the polynomial-chaos designs are a few thousand rows by
tens of columns) and gains nothing from more threads, while OpenBLAS's idle threads spin
for a while after every call, on the cores the Rust core's threads are using: a fifth of
the CPU time of ``blh-rs paper --no-figures`` on a 2-core machine went to that spinning.
"""

from __future__ import annotations

import functools


def single_blas_thread(fn):
    """Runs ``fn`` with every BLAS library loaded when it starts limited to one thread
    (threadpoolctl), restored when it returns."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1, user_api="blas"):
            return fn(*args, **kwargs)

    return wrapper
