"""What a controller sees of the plant: its actuator sensors, quantised by an encoder, noisy and late.

One :class:`Sensors` object serves both closed loops. Its CasADi Function ``Sensors.measure``,
``(y, noise, quantum) -> measured``, is the one formula of a measurement: the plant's actuator
positions and rates (the plant's ``sense`` Function) turned into readings by the plant's encoders
(their offsets and scales, ``Model.encoders``), the readings rounded to the encoder's resolution,
the noise added, then turned back into coordinates with the encoders the controller's model
believes in (the drive configured from that model file). Both encoders the identity (no
``encoders`` section, the usual case): the plant's positions, rounded, plus the noise. The compiled loop calls it symbolically inside its
chunk; the Python loop calls it numerically; they agree to the last bit because they evaluate the
same expression. A delay of ``d`` control periods shows the controller at sample ``k`` the
measurement of sample ``max(k - d, 0)``: in the compiled loop a buffer of the ``d`` last
measurements in the loop state (:meth:`Sensors.shift`), in the Python loop their history.
"""

import casadi as ca
import numpy as np

from ..errors import InputError

__all__ = ["Sensors", "measurement", "quantised", "encoder_quantum"]


def quantised(theta, quantum):
    """``theta`` rounded to a multiple of ``quantum`` (numbers or CasADi; ``quantum = 0``: unchanged).

    Parameters
    ----------
    theta : array or casadi.SX or casadi.MX
        Actuator positions [m or rad].
    quantum : float or casadi.SX or casadi.MX
        The encoder's resolution in the same unit (0: no encoder).
    """
    if isinstance(theta, (ca.SX, ca.MX)) or isinstance(quantum, (ca.SX, ca.MX)):
        return ca.if_else(quantum > 0, ca.floor(theta / ca.fmax(quantum, 1e-300) + 0.5) * quantum, theta)
    return np.floor(theta / quantum + 0.5) * quantum if quantum > 0 else theta


def encoder_quantum(plant_model, counts):
    """The actuator coordinate per encoder count of the plant, ``2 pi / (G counts)`` (0 without an encoder).

    Parameters
    ----------
    plant_model : Model
        The plant (its transmission gain ``G`` turns motor angles into actuator coordinates).
    counts : int or None
        Counts per motor revolution.

    Raises
    ------
    InputError
        Counts given for a plant without a transmission (its motors are not described).
    """
    if counts is None:
        return 0.0
    if plant_model.actuation.transmission is None:
        raise InputError("an encoder on the motor shaft needs the plant's transmission (its model's "
                         "actuators.transmission section)", argument="encoder_counts")
    return float(plant_model.actuation.encoder_resolution(counts))


class Sensors:
    """A plant's actuator sensors as the controller reads them.

    Parameters
    ----------
    plant : Plant
        Its ``sense`` Function ``y -> (theta, thetadot)`` gives the true actuator positions and rates.
    quantum : float
        Encoder resolution of the positions [m or rad] (0: none).
    delay : int
        Control periods by which the controller's measurements are late.
    noise : (K + 1, 2 n_actuators) array
        The noise of control samples ``0 .. K`` on ``(theta, thetadot)``, drawn up front.
    draw : callable, optional
        ``draw() -> (2 n_actuators,)`` a fresh noise draw, for continuous control (which has no
        samples); None: no noise there.
    seen_by : Model, optional
        The controller's model, whose ``encoders`` turn readings into coordinates (default: the plant's,
        so readings come back as the true coordinates).

    Attributes
    ----------
    measure : casadi.Function
        ``(y, noise, quantum) -> measured`` with ``measured = (quantised(theta) + noise[:m], thetadot +
        noise[m:])`` (2 n_actuators,).
    history : dict
        ``history[k]``: the fresh measurement (2 n_actuators,) of control sample ``k``.
    last : (2 n_actuators,) array or None
        The last fresh measurement taken.
    """

    def __init__(self, plant, quantum=0.0, delay=0, noise=None, draw=None, seen_by=None):
        self.m = plant.model.n_actuators
        self.quantum, self.delay, self.draw = float(quantum), int(delay), draw
        self.noise = np.zeros((1, 2 * self.m)) if noise is None else np.asarray(noise, dtype=float)
        self.measure = measurement(plant, plant.model if seen_by is None else seen_by)
        self.history = {}
        self.last = None

    def shift(self, delayed, fresh):
        """The compiled loop's delay buffer (CasADi): what the controller sees and the buffer's next value.

        Parameters
        ----------
        delayed : (2 n_actuators, delay) casadi.MX
            The ``delay`` last measurements, oldest first (ignored without a delay).
        fresh : (2 n_actuators,) casadi.MX
            This sample's measurement.

        Returns
        -------
        seen : (2 n_actuators,) casadi.MX
        delayed_next : (2 n_actuators * delay,) casadi.MX
        """
        if not self.delay:
            return fresh, ca.MX(0, 1)
        return delayed[:, 0], ca.vec(ca.horzcat(delayed[:, 1:], fresh))

    def fresh(self, state, k=None):
        """The measurement ``(theta, thetadot)`` of the plant ``state`` at sample ``k`` (None: continuous control,
        a fresh noise draw, none without noise); sample ``k``'s is kept in ``history``."""
        if k is not None:
            k_noise = self.noise[k]
        else:
            k_noise = self.noise[0] if self.draw is None else self.draw()
        out = np.asarray(self.measure(state, k_noise, self.quantum), dtype=float).ravel()
        if k is not None:
            self.history[k] = out
        self.last = out
        return out[:self.m], out[self.m:]

    def seen(self, state, k=None):
        """What the controller sees at sample ``k``: ``(theta, thetadot)``, each (n_actuators,)."""
        out = self.fresh(state, k)
        if k is None or not self.delay:
            return out
        late = self.history[max(k - self.delay, 0)]
        return late[:self.m], late[self.m:]

    def store(self, k0, rows):
        """The fresh measurements (rows, 2 n_actuators) of samples ``k0, k0 + 1, ...`` that a compiled chunk took."""
        for i, row in enumerate(rows):
            self.history[k0 + i] = np.asarray(row, dtype=float)

    def buffer(self, k):
        """The measurements a compiled chunk starting at sample ``k`` holds back, (2 n_actuators, delay), oldest
        first."""
        if not self.delay:
            return np.zeros((2 * self.m, 0))
        return np.column_stack([self.history[max(j, 0)] for j in range(k - self.delay, k)])


_MEASUREMENTS = {}


def measurement(plant, seen_by=None):
    """The plant's measurement Function ``(y, noise, quantum) -> measured`` as the model ``seen_by`` reads it
    (default the plant's own; built once per plant, reading model and process)."""
    seen_by = plant.model if seen_by is None else seen_by
    key = (id(plant), id(seen_by))
    if key not in _MEASUREMENTS:
        m = plant.model.n_actuators
        y = ca.SX.sym("y", plant.sense.size1_in(0))
        noise, quantum = ca.SX.sym("noise", 2 * m), ca.SX.sym("quantum")
        theta, thetadot = plant.sense(y)
        true, believed = plant.model.encoders, seen_by.encoders
        reading = quantised(true.reading(theta), quantum) + noise[:m]
        rate = true.reading_rate(thetadot) + noise[m:]
        measured = ca.vertcat(believed.coordinates(reading), believed.rate(rate))
        fn = ca.Function("measure", [y, noise, quantum], [measured], ["y", "noise", "quantum"], ["measured"])
        _MEASUREMENTS[key] = (plant, seen_by, fn)  # holds both: their ids stay unique
    return _MEASUREMENTS[key][2]
