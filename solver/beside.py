"""Work done beside the caller: in a forked second process where this one has a second core to give it.

The solver hands over only work whose result is the same wherever it is found — a function of the state at
the moment it is handed over, drawing on nothing the caller changes afterwards — so a result never depends on
whether a second process was there: where none can start, or it dies, the work is done here when its result is
asked for. A forked child shares the caller's memory as it was at the fork (copy on write): nothing is pickled
but the result.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import threading

# whether work may be handed to a second process at all: a batch worker sets it False (the pool already has a
# worker on every core, app.batch)
BESIDE = True
# the least variables of a stage whose budget rule's tries are worked out beside it (solver.backends._Tries), where a
# second core is free: below it a try costs less than starting a process does
BESIDE_FROM = 40


# seconds a second process may take before its work is done here instead (it hung: the same result, later)
PATIENCE = 300.0


def second_core() -> bool:
    """Whether work may go to a second process: where :data:`BESIDE`, on Linux (where a fork is safe after what
    numpy loads; macOS lists fork but its frameworks are not), in a process with no other thread (a fork copies only
    the forking thread: a lock another one held, as under ``snippet play``'s server, would stay held in the copy),
    not a daemon process, and able to run on more than one core."""
    if (not BESIDE or not sys.platform.startswith("linux") or threading.active_count() > 1
            or multiprocessing.current_process().daemon or "fork" not in multiprocessing.get_all_start_methods()):
        return False
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # no affinity to read (macOS)
        cores = os.cpu_count() or 1
    return cores > 1


class Beside:
    """``function()`` worked out beside the caller: with ``parallel``, in a forked process while the caller goes on
    (where one cannot start, or it dies, here when the result is asked for); else here, when it is asked for."""

    def __init__(self, function, parallel: bool):
        self.function, self.process, self.receive = function, None, None
        if parallel:
            send = None
            try:
                context = multiprocessing.get_context("fork")
                self.receive, send = context.Pipe(duplex=False)
                self.process = context.Process(target=_work, args=(function, send), daemon=True)
                self.process.start()
            except (OSError, ValueError, AssertionError):  # no fork here, or no room for a process
                self.process = None
                if self.receive is not None:
                    self.receive.close()
            finally:
                if send is not None:
                    send.close()  # the child's end: once the child exits, recv here sees the end of the pipe

    def ready(self) -> bool:
        """Whether asking for the result would not wait for another process: it is in, that process is gone, or none
        was started (the work is then done here, when asked for)."""
        if self.process is None:
            return True
        try:
            return self.receive.poll()
        except (EOFError, OSError):
            return True  # the process is gone: result() works it out here

    def result(self):
        if self.process is not None:
            try:  # a process that died (out of memory, killed) or hung: the work is done here
                out = self.receive.recv() if self.receive.poll(PATIENCE) else None
            except (EOFError, OSError):
                out = None
            finally:
                self.close()
            if out is not None:
                return out[0]
        return self.function()

    def close(self) -> None:
        """Let the process go, wanted or not (a daemon: it dies with this one at the latest)."""
        if self.process is not None:
            self.receive.close()
            if self.process.is_alive():
                self.process.terminate()
            self.process.join()
            self.process = None


def _work(function, send) -> None:
    """A :class:`Beside` process's work: ``(result,)``, or None where it failed (the caller works it out again
    and meets the failure itself)."""
    try:
        out = (function(),)
    except BaseException:  # noqa: BLE001 - reported by the caller's own try
        out = None
    try:
        send.send(out)
    except (OSError, ValueError):
        pass
    send.close()
