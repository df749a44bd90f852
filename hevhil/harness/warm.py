"""`python -m hevhil.harness.warm`: every kernel a run uses compiled (or loaded) once, so the
on-disk cache is warm before anything starts nodes against a deadline.

numba keeps the machine code beside the sources (``__pycache__``) or in ``NUMBA_CACHE_DIR``;
a process that finds it there loads it in well under a second, one that does not compiles
for tens of seconds (`python -m benchmarks` reports both). CI runs this after installing,
the Docker image at build, the test suite once per session (tests/conftest.py).
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable

from hevhil.compiled import cache_dir, jit_disabled
from hevhil.config import Config, load_config
from hevhil.config.paths import default_config_dir
from hevhil.harness.simulate import simulate
from hevhil.protocol.dbc import load_dbc

SHORT_S = 0.1  # numba compiles a whole kernel at its first call: a few steps of each case do


def warm_up(config: Config | None = None) -> float:
    """A short in-process run of every case (the nodes' step, measure and set-up kernels);
    the seconds it took."""
    config = load_config(default_config_dir()) if config is None else config
    started = time.perf_counter()
    for case in load_dbc().cases:
        simulate(config, case, duration_s=SHORT_S)
    return time.perf_counter() - started


def warm_up_saying(say: Callable[[str], None], after_s: float = 3.0) -> float:
    """`warm_up`, saying so when it compiles (takes over `after_s`): the first run after an
    install or an edit to a kernel source would otherwise sit silent for tens of seconds."""
    notice = threading.Timer(after_s, say, ["compiling the hot path's kernels (once: the next "
                                            "runs load them from the cache) ..."])
    notice.start()
    try:
        took = warm_up()
    finally:
        notice.cancel()
    if took > after_s:
        say(f"kernels compiled in {took:.0f} s")
    return took


def main() -> int:
    where = cache_dir() or "beside the sources (__pycache__)"
    mode = "off (NUMBA_DISABLE_JIT)" if jit_disabled() else f"cache {where}"
    print(f"hevhil.harness.warm: kernels compiled or loaded in {warm_up():.1f} s; {mode}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
