"""Process pools that stop at once when the command is interrupted.

Workers ignore Ctrl-C (the terminal sends it to the whole process group) and leave SIGTERM
at its default, so only the parent reacts: it cancels what has not started and terminates
the workers, instead of waiting for every submitted task or printing one traceback per
worker.
"""

from __future__ import annotations

import signal
from concurrent.futures import ProcessPoolExecutor


def ignore_interrupts() -> None:
    """Pool initializer: the worker leaves SIGINT to its parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def stop_now(pool: ProcessPoolExecutor) -> None:
    """Cancel the pool's pending tasks and terminate its workers without waiting."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        proc.terminate()
