"""One BLAS thread for the small, latency-bound linear algebra of the solvers.

The matrices in Problem 1 and in the planner's correction are tiny: extra BLAS threads only
spin, and with them the last bits of results depend on the thread count. The controller is
built once (scanning the loaded libraries costs about a millisecond), then reused.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import lru_cache, wraps
from typing import Any, TypeVar

from threadpoolctl import ThreadpoolController

F = TypeVar("F", bound=Callable[..., Any])


@lru_cache(maxsize=1)
def _controller() -> ThreadpoolController:
    import numpy  # noqa: F401  (load the BLAS libraries before the scan)
    import scipy.linalg  # noqa: F401

    return ThreadpoolController()


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """Limit every loaded BLAS library to one thread inside the block."""
    with _controller().limit(limits=1, user_api="blas"):
        yield


def on_one_blas_thread(func: F) -> F:
    """Decorator form of :func:`one_blas_thread`."""

    @wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with one_blas_thread():
            return func(*args, **kwargs)

    return wrapper  # type: ignore[return-value]
