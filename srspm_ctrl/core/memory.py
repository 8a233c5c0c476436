"""What a computation may take of this machine's memory: checked before the work starts, never found out by the kernel."""

import os

from ..errors import InputError

__all__ = ["available_memory", "memory_budget", "check_memory"]


def available_memory():
    """Bytes of physical memory available to this process (total when the system does not say), or None."""
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def memory_budget(max_bytes=None):
    """The bytes one computation may use: ``max_bytes``, else half of what is free (4 GB when unknown)."""
    return max_bytes if max_bytes is not None else (available_memory() or 8e9) / 2


def check_memory(needed, what, argument, advice, max_bytes=None):
    """Refuse a computation whose estimate ``needed`` [bytes] exceeds :func:`memory_budget`.

    Parameters
    ----------
    needed : float
        The estimate [bytes].
    what : str
        What needs it, as the message's subject: ``"a design over 3600 s"``.
    argument : str
        The flag or argument to name.
    advice : str
        What to change.

    Raises
    ------
    InputError
    """
    budget = memory_budget(max_bytes)
    if needed > budget:
        raise InputError(f"{what} needs about {needed / 1e9:.1f} GB, more than this machine has free "
                         f"({budget / 1e9:.1f} GB): {advice}", argument=argument)
