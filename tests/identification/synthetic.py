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
    sine, cosine = rng.normal(size=(model.n_task, harmonics)), rng.normal(size=(model.n_task, harmonics))
    sine[:, -1] = -sine[:, :-1].sum(axis=1)
    cosine[:, -1] = -(cosine[:, :-1] @ k[:-1]) / k[-1]
    home, half = model.mechanism.home, model.mechanism.workspace[1]
    trial = fourier(home, 1.0 / duration, sine, cosine)
    x, _, _ = trial.sample(np.linspace(0.0, duration, 2001))
    scale = excursion * np.min(half / np.max(np.abs(x - home), axis=0))
    return fourier(home, 1.0 / duration, sine * scale, cosine * scale)


def synthetic_log(machine, trajectory, rate=500.0, noise=0.0, seed=0):
    """The log ``machine`` would write following ``trajectory`` exactly: (Log, x (N, n_task)).

    The efforts logged are the drive's commands, each held over its period: the ones whose effort, through
    the machine's current loop (a first-order lag at its ``current_bandwidth``, none without a motor),
    averaged over the periods either side of each sample, is the machine's inverse dynamics and friction
    at that sample (solved forward in time, sample by sample; the identification reads a log this way).
    """
    t = np.arange(0.0, trajectory.duration, 1.0 / rate)
    x, xd, xdd = trajectory.sample(t)
    tf = machine.task_functions
    theta = np.asarray(tf["actuator_coordinates"].map(len(t))(x.T), dtype=float).T
    m, n = machine.n_actuators, machine.n_task
    jac = np.asarray(tf["actuator_jacobian"].map(len(t))(x.T), dtype=float).T.reshape(len(t), n, m).transpose(0, 2, 1)
    thetadot = np.einsum("kij,kj->ki", jac, xd)
    tau = np.asarray(tf["inverse_dynamics"].map(len(t))(x.T, xd.T, xdd.T), dtype=float).T
    tau = tau + machine.actuator_friction(thetadot)
    rng = np.random.default_rng(seed)
    theta = theta + noise * rng.normal(size=theta.shape)
    return Log(t, theta, effort=_held_commands(machine, tau, rate), source="synthetic", kind="synthetic"), x


def _held_commands(machine, wanted, rate):
    """The held commands (N, m) whose period means, averaged either side of each sample, are ``wanted``."""
    bandwidth = machine.actuation.current_bandwidth if machine.actuation.present else None
    d = 0.0 if bandwidth is None else np.exp(-2 * np.pi * bandwidth / rate)
    share = 0.0 if bandwidth is None else (1 - d) * rate / (2 * np.pi * bandwidth)  # of the instant in the mean
    u = np.empty_like(wanted)
    instant = wanted[0].copy()
    mean = wanted[0].copy()
    for k in range(len(wanted)):
        if k:
            mean = 2 * wanted[k] - mean
        u[k] = (mean - share * instant) / (1 - share)
        instant = d * instant + (1 - d) * u[k]
    return u


def newcomer(platform_mass=150.0, payload=None, friction=None, rotor_inertia=None, family="srspm_electric"):
    """A nominal electric SRSPM with a heavy cabin and the machine it stands for: (nominal Model, machine Model).

    ``payload`` (mass, com, inertia of the true platform), ``friction`` (the true actuators' friction keys) and
    ``rotor_inertia`` make the true machine differ from the nominal one as a worn, loaded machine does;
    ``family`` the shipped electric model it is built on.
    """
    import srspm_ctrl as sc

    cabin = {"mass": platform_mass, "com": [0.0, 0.0, 0.0], "inertia": [0.35 * platform_mass, 0.0, 0.0,
                                                                         0.35 * platform_mass, 0.0,
                                                                         0.6 * platform_mass]}
    nominal = sc.Model(sc.load_model(family).spec.with_overrides({"bodies": {"platform": cabin}}))
    overrides = {"bodies": {"platform": payload or cabin}}
    actuators = {}
    if friction:
        actuators["friction"] = friction
    if rotor_inertia is not None:
        actuators["rotor_inertia"] = rotor_inertia
    if actuators:
        overrides["actuators"] = actuators
    return nominal, sc.Model(nominal.spec.with_overrides(overrides))


UNTUNED = {
    # name: (newcomer's arguments, position noise [m or rad], encoder step [m or rad] or None)
    "heavy_cabin_stribeck": (dict(payload={"mass": 235.0, "com": [0.08, -0.05, 0.35],
                                           "inertia": [80.0, 2.0, -3.0, 85.0, 1.5, 130.0]},
                                  friction={"coulomb": 45.0, "static": 70.0, "stribeck_velocity": 0.02,
                                            "viscous": 450.0}, rotor_inertia=2.3e-4), 1e-6, None),
    "light_cabin_no_peak": (dict(platform_mass=60.0,
                                 payload={"mass": 95.0, "com": [-0.06, 0.1, 0.2],
                                          "inertia": [30.0, -1.0, 0.5, 26.0, 2.0, 45.0]},
                                 friction={"coulomb": 25.0, "static": 25.0, "viscous": 300.0},
                                 rotor_inertia=1.2e-4), 2e-6, None),
    "encoder_sharp_peak": (dict(platform_mass=100.0,
                                payload={"mass": 140.0, "com": [0.02, 0.03, -0.1],
                                         "inertia": [40.0, 0.5, 1.0, 42.0, -0.8, 70.0]},
                                friction={"coulomb": 30.0, "static": 55.0, "stribeck_velocity": 0.01,
                                          "viscous": 250.0}, rotor_inertia=1.9e-4), 3e-7, 1e-6),
}
"""Machines the identification was not tuned to (the coverage tests' and their study's)."""


def untuned_logs(name, seed=0, duration=20.0, rate=1000.0):
    """(nominal, machine, log, held-out log) of one of :data:`UNTUNED`: commanded efforts, noisy positions."""
    arguments, noise, step = UNTUNED[name]
    nominal, machine = newcomer(**arguments)
    logs = []
    for k in range(2):
        log, _ = synthetic_log(machine, random_excitation(nominal, seed=100 * seed + 11 + k, duration=duration),
                               rate=rate, noise=noise, seed=100 * seed + 3 + k)
        if step is not None:
            log = Log(log.t, step * np.round(log.theta / step), effort=log.effort, source=log.source,
                      kind=log.kind)
        logs.append(log)
    return nominal, machine, logs[0], logs[1]
