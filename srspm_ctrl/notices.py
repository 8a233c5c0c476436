"""Long steps made visible on a terminal: a line on standard error for every step that takes more than a couple of
seconds.

Planning a timing, compiling a library on first use, designing an excitation: each is wrapped in
:func:`long_step`. When standard error is a terminal, a step still running after :data:`DELAY_S` says so
(``"planning the time-optimal timing ..."``) and then how long it took; under the CLI's ``--quiet`` only the
closing line is written. Quick steps stay silent, and so does every step when standard error is a pipe, a file
or a notebook's stream: an error stream a program reads (or a test) holds the refusals alone, one line each.
:func:`set_notices` turns them off or on.
"""

import contextlib
import sys
import threading
import time

__all__ = ["long_step", "set_notices", "notices_enabled", "DELAY_S"]

DELAY_S = 2.0
"""A step is announced once it has run this long [s]."""

_STATE = {"enabled": True, "live": True}
_LOCK = threading.Lock()
_ACTIVE = threading.local()  # the step in progress on this thread: an inner step stays silent


def set_notices(enabled, *, live=True):
    """Turn the long-step lines on or off for this process; ``live=False`` keeps only the closing lines.

    Returns
    -------
    (bool, bool)
        The previous ``(enabled, live)``.
    """
    previous = (_STATE["enabled"], _STATE["live"])
    _STATE.update(enabled=bool(enabled), live=bool(live))
    return previous


def notices_enabled():
    return _STATE["enabled"]


def _write(text):
    with _LOCK:
        try:
            print(text, file=sys.stderr, flush=True)
        except (OSError, ValueError):  # a closed or broken stderr: the step itself goes on
            pass


@contextlib.contextmanager
def long_step(label, *, done=None):
    """Announce ``label`` if the block runs longer than :data:`DELAY_S`.

    Parameters
    ----------
    label : str
        What is happening, as a phrase: ``"compiling update_mpc (first use; cached afterwards)"``.
    done : callable, optional
        ``done() -> str``: what to add to the closing line (``"1.403 s planned"``), called when the
        block ends without an error.

    Yields
    ------
    None
    """
    terminal = getattr(sys.stderr, "isatty", lambda: False)()
    if not _STATE["enabled"] or not terminal or getattr(_ACTIVE, "label", None) is not None:
        yield
        return
    _ACTIVE.label = label
    start = time.perf_counter()
    announced = threading.Event()
    timer = None
    if _STATE["live"]:
        def announce():
            announced.set()
            _write(f"{label} ...")

        timer = threading.Timer(DELAY_S, announce)
        timer.daemon = True
        timer.start()
    try:
        yield
    except BaseException:
        if timer is not None:
            timer.cancel()
        raise
    else:
        if timer is not None:
            timer.cancel()
        elapsed = time.perf_counter() - start
        if elapsed >= DELAY_S or announced.is_set():
            extra = ""
            if done is not None:
                extra = f": {done()}"
            _write(f"{label}: done in {elapsed:.1f} s{extra}")
    finally:
        _ACTIVE.label = None
