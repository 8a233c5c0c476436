"""Logs of a known machine, made without the identification code: a random Fourier motion at rest at both ends
through the closed-form inverse kinematics, and its efforts by the machine's own inverse dynamics (the Newton-Euler
route) plus its friction law."""

import numpy as np

from srspm_ctrl.identification.logs import Log
from srspm_ctrl.trajectories.fourier import fourier


def random_excitation(model, seed=0, harmonics=5, duration=10.0, excursion=0.45):
    """A Fourier trajectory about home, at rest at 0 and at its period, its excursions ``excursion`` of the box."""
    rng = np.random.default_rng(seed)
    k = np.arange(1, harmonics + 1)
    sine, cosine = rng.normal(size=(6, harmonics)), rng.normal(size=(6, harmonics))
    sine[:, -1] = -sine[:, :-1].sum(axis=1)
    cosine[:, -1] = -(cosine[:, :-1] @ k[:-1]) / k[-1]
    home, half = model.mechanism.home, model.mechanism.workspace[1]
    trial = fourier(home, 1.0 / duration, sine, cosine)
    x, _, _ = trial.sample(np.linspace(0.0, duration, 2001))
    scale = excursion * np.min(half / np.max(np.abs(x - home), axis=0))
    return fourier(home, 1.0 / duration, sine * scale, cosine * scale)


def synthetic_log(machine, trajectory, rate=500.0, noise=0.0, seed=0):
    """The log ``machine`` would write following ``trajectory`` exactly: (Log, x (N, 6))."""
    t = np.arange(0.0, trajectory.duration, 1.0 / rate)
    x, xd, xdd = trajectory.sample(t)
    tf = machine.task_functions
    theta = np.asarray(tf["actuator_coordinates"].map(len(t))(x.T), dtype=float).T
    jac = np.asarray(tf["actuator_jacobian"].map(len(t))(x.T), dtype=float).T.reshape(len(t), 6, 6).transpose(0, 2, 1)
    thetadot = np.einsum("kij,kj->ki", jac, xd)
    tau = np.asarray(tf["inverse_dynamics"].map(len(t))(x.T, xd.T, xdd.T), dtype=float).T
    tau = tau + machine.actuator_friction(thetadot)
    rng = np.random.default_rng(seed)
    theta = theta + noise * rng.normal(size=theta.shape)
    return Log(t, theta, effort=tau, source="synthetic", kind="synthetic"), x
