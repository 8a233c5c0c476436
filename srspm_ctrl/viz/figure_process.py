"""Figures drawn by a process of their own, forked before the runs so that it imports matplotlib meanwhile.

Importing matplotlib takes about half a second, as long as a cached run of a short scenario; on a
second core the two overlap. :class:`FigureProcess` forks at once (the parent holds only its main
thread then), the child imports matplotlib and waits; each :meth:`FigureProcess.plot` sends it a
result and a folder (pickled: series, summary and the models by their specs) and waits for the
paths it wrote. Where forking is not possible (no ``fork``, one core, other threads running) or
the child fails, the figures are drawn in this process, as
:meth:`~srspm_ctrl.simulation.results.SimulationResult.plot` does.
"""

import dataclasses
import os
import pickle
import struct
import sys
import threading
import traceback

__all__ = ["FigureProcess"]

_HEADER = struct.Struct("<Q")


def _send(stream, value):
    data = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


def _receive(stream):
    header = stream.read(_HEADER.size)
    if len(header) < _HEADER.size:
        raise EOFError("the other side closed")
    size = _HEADER.unpack(header)[0]
    data = stream.read(size)
    if len(data) < size:
        raise EOFError("the other side closed mid-message")
    return pickle.loads(data)


class FigureProcess:
    """A forked process that draws results' figures (see the module docstring); a context manager.

    Attributes
    ----------
    forked : bool
        Whether a child draws (False: :meth:`plot` draws in this process).
    """

    def __init__(self):
        self.forked = False
        self._pid = None
        if not (hasattr(os, "fork") and (os.cpu_count() or 1) > 1 and threading.active_count() == 1):
            return
        jobs_r, jobs_w = os.pipe()
        done_r, done_w = os.pipe()
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # the child: import, then draw what it is sent until the parent closes the pipe
            os.close(jobs_w)
            os.close(done_r)
            code = 0
            try:
                _serve(os.fdopen(jobs_r, "rb"), os.fdopen(done_w, "wb"))
            except BaseException:  # noqa: BLE001 - the parent draws what this child could not
                code = 1
            finally:
                os._exit(code)
        os.close(jobs_r)
        os.close(done_w)
        self._jobs, self._done = os.fdopen(jobs_w, "wb"), os.fdopen(done_r, "rb")
        self._pid, self.forked = pid, True

    def plot(self, result, folder):
        """Draw ``result``'s figures into ``folder``; the paths written (as
        :meth:`~srspm_ctrl.simulation.results.SimulationResult.plot`)."""
        if self.forked:
            try:
                sent = dataclasses.replace(result, meta={k: _Deferred(v) for k, v in result.meta.items()})
                _send(self._jobs, (sent, str(folder)))
                ok, value = _receive(self._done)
                if ok:
                    return value
            except (OSError, EOFError, pickle.PicklingError, TypeError, AttributeError):
                self.close()
        return result.plot(folder)

    def close(self):
        """End the child (waits for it); later figures are drawn in this process."""
        if not self.forked:
            return
        self.forked = False
        for stream in (self._jobs, self._done):
            try:
                stream.close()
            except OSError:
                pass
        try:
            os.waitpid(self._pid, 0)
        except ChildProcessError:
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class _Deferred:
    """An object of a result's ``meta`` (a model), unpickled in the child only when a figure reads it.

    A model is sent by its spec and built again on first use: the figures of most runs never read it,
    and building it (with CasADi's import) would cost the child a third of a second.
    """

    def __init__(self, value):
        self._data = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)

    def __getattr__(self, name):
        if name.startswith("__") or name == "_data":
            raise AttributeError(name)
        if "_value" not in self.__dict__:
            self.__dict__["_value"] = pickle.loads(self._data)
        return getattr(self.__dict__["_value"], name)


def _serve(jobs, done):
    from .plotting import prepare

    prepare(docstrings=False)
    while True:
        try:
            result, folder = _receive(jobs)
        except EOFError:
            return
        try:
            _send(done, (True, result.plot(folder)))
        except Exception:  # noqa: BLE001 - said to the parent, which draws the figures itself
            _send(done, (False, traceback.format_exc()))
