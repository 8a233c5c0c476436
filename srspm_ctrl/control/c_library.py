"""The ``c_library`` controller: an exported C controller library run inside the Python closed loop.

Software in the loop: ``controller: {type: c_library, path: DIR}`` loads ``DIR/libNAME.so`` (an export of
``srspm-ctrl codegen SCENARIO --build``, :mod:`~srspm_ctrl.deploy.library`) through ``ctypes`` and calls its
``NAME_init`` when the run starts and ``NAME_step`` every control period, so the loop runs the very C a
machine would. The library carries its own gains and limits (those it was exported with) and, unless it
was exported with a streamed reference, its own reference; a streamed one gets, every period, a preview window
of the scenario's trajectory (its samples, one per spacing, as a front end would send them). The control period
is the export's, and the scenario's model must be the export's model.

One library holds one running controller (its memory is the library's static storage): two runs of the
same library at the same time in one process would share it.
"""

import ctypes
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, NumericalError
from ..spec.schema import REQUIRED, setting
from .base import Controller, ControllerData, ControllerSettings

__all__ = ["CLibrary", "CLibrarySettings"]


@dataclass(frozen=True)
class CLibrarySettings(ControllerSettings):
    """Where the exported library is; its rate must be the export's (the default: taken from it)."""

    path: str = setting(REQUIRED, "string", "folder of an exported controller (controller.json, libNAME.so)")
    rate: float = setting(None, "nonnegative", "control rate [Hz]: the export's (default)", maximum=1e6, unit="Hz")


class CLibrary(Controller):
    """An exported C controller (``NAME_init``, ``NAME_step``) as a controller of the protocol.

    Parameters
    ----------
    settings : CLibrarySettings, optional
    **options
        ``path`` (required), ``rate``.
    """

    name = "c_library"
    Settings = CLibrarySettings
    RUNTIME_SETTINGS = ()

    @classmethod
    def control_rate(cls, settings):
        """``rate`` when given, else the export's (from its ``controller.json``; None when it cannot be read)."""
        if settings.rate is not None:
            return settings.rate
        try:
            own = json.loads((Path(settings.path) / "controller.json").read_text())["period_s"]
        except (OSError, ValueError, KeyError, TypeError):
            return None  # setup names the missing or unreadable export
        return 1.0 / own if own else 0.0

    def setup(self, model, reference, period=None, codegen=None):
        folder = Path(self.settings.path)
        manifest_path = folder / "controller.json"
        if not manifest_path.is_file():
            raise InputError(f"{folder} holds no exported controller (controller.json)", argument="path")
        self.manifest = json.loads(manifest_path.read_text())
        own = self.manifest["period_s"]
        if period is None and self.settings.rate is not None:
            period = 1.0 / self.settings.rate if self.settings.rate else None
        if period is not None and own is not None and abs(period - own) > 1e-12 * own:
            raise InputError(f"the library was exported for a {own:g} s period, not {period:g} s", argument="rate")
        if model.spec.name != self.manifest["model"] or model.n_actuators != self.manifest["n_actuators"]:
            raise InputError(f"the library was exported for model {self.manifest['model']!r} "
                             f"({self.manifest['n_actuators']} actuators), not {model.spec.name!r}", argument="path")
        return super().setup(model, reference, own, codegen)

    def _build(self):
        folder = Path(self.settings.path)
        name = self.manifest["name"]
        path = folder / f"lib{name}.so"
        if not path.is_file():
            raise InputError(f"{path} is not built: run make in {folder} (or srspm-ctrl codegen ... --build)",
                             argument="path")
        self.library = ctypes.CDLL(str(path.resolve()))
        real = ctypes.c_float if self.manifest["precision"] == "single" else ctypes.c_double
        self._real = np.float32 if self.manifest["precision"] == "single" else np.float64
        pointer = ctypes.POINTER(real)
        self._init = getattr(self.library, f"{name}_init")
        self._init.restype = ctypes.c_int
        self._step = getattr(self.library, f"{name}_step")
        preview = self.manifest.get("preview")
        self._step.argtypes = [real, pointer, pointer, pointer] + ([pointer] if preview else [])
        self._preview_offsets = None
        if preview:  # the reference's samples at t + j * spacing, one row (pose, rate, acceleration) each
            self._preview_offsets = preview["spacing_s"] * np.arange(preview["samples"])
            self._preview = self.reference.function.map(preview["samples"])
        self._step.restype = ctypes.c_int
        self._reference = getattr(self.library, f"{name}_reference")
        self._reference.restype = pointer
        self._pointer = pointer
        self.update = None  # the loop calls step: the C runs once per period

    def initial_memory(self, x_estimate):
        return np.zeros(0)

    def create_data(self, x_estimate=None):
        """A fresh data object; the library's own memory is reset (``NAME_init``)."""
        self.require_setup()
        self._init()
        return ControllerData(memory=np.zeros(0))

    def step(self, data, t, theta, thetadot):
        start = time.perf_counter()
        theta = np.ascontiguousarray(theta, dtype=self._real)
        thetadot = np.ascontiguousarray(thetadot, dtype=self._real)
        tau = np.zeros(self.model.n_actuators, dtype=self._real)
        streamed = []
        if self._preview_offsets is not None:
            window = np.ascontiguousarray(np.vstack(
                [np.asarray(v) for v in self._preview((t + self._preview_offsets).reshape(1, -1))]).T, self._real)
            streamed = [window.ctypes.data_as(self._pointer)]
        status = self._step(float(t), theta.ctypes.data_as(self._pointer), thetadot.ctypes.data_as(self._pointer),
                            *streamed, tau.ctypes.data_as(self._pointer))
        if status != 0:
            raise NumericalError(f"{self.manifest['name']}_step reported an invalid update", quantity="tau", time=t)
        x_ref = np.ctypeslib.as_array(self._reference(), shape=(self.model.n_task,)).astype(float)
        data.last_reference = (x_ref, np.zeros(self.model.n_actuators))
        data.updates += 1
        data.work.append(0)
        data.update_time_s += time.perf_counter() - start
        return tau.astype(float)

    def describe(self):
        m = self.manifest
        return f"exported {m['controller']} ({m['precision']} precision) from {self.settings.path}"
