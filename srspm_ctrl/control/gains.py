"""PD gains of a linearised error dynamics, and what python-control says about them."""

import warnings
from dataclasses import dataclass

import numpy as np

__all__ = ["Gains", "sampled_axis_report", "sampled_loop"]


@dataclass(frozen=True)
class Gains:
    """Diagonal PD gains of the linearised error dynamics ``e'' + K_d e' + K_p e = 0``.

    Attributes
    ----------
    kp : (n,) ndarray
        Stiffness [1/s^2].
    kd : (n,) ndarray
        Damping [1/s].
    """

    kp: np.ndarray
    kd: np.ndarray

    @classmethod
    def from_values(cls, kp=2000.0, kd=None, natural_frequency=None, damping=None, n=6):
        """Gains from ``kp, kd`` (scalar or per axis) or from ``natural_frequency`` [rad/s] and ``damping``.

        The default is the report's ``K_p = 2000``, ``K_d = 2 sqrt(2000)`` (critically damped).
        """
        if natural_frequency is not None:
            zeta = 1.0 if damping is None else damping
            wn = np.broadcast_to(np.asarray(natural_frequency, float), (n,))
            zeta = np.broadcast_to(np.asarray(zeta, float), (n,))
            return cls(kp=wn**2, kd=2 * zeta * wn)
        kp = np.broadcast_to(np.asarray(2000.0 if kp is None else kp, float), (n,)).copy()
        kd = 2 * np.sqrt(kp) if kd is None else np.broadcast_to(np.asarray(kd, float), (n,)).copy()
        return cls(kp=kp, kd=kd)

    @classmethod
    def from_bandwidth(cls, natural_frequency=None, crossover=None, damping=1.0, rate=None, delay=0, n=6):
        """Gains for a natural frequency [rad/s] (or an open-loop crossover [rad/s]) and damping, optionally
        for a sampled loop at ``rate`` [Hz] with ``delay`` periods.

        Continuous (``rate`` None): ``kp = wn^2``, ``kd = 2 zeta wn``; a ``crossover`` is turned into the
        ``wn`` whose loop ``(kd s + kp) / s^2`` crosses there. Sampled: the gains that put the dominant
        closed-loop pole pair at ``exp(s T)`` of the continuous design -- by pole placement without
        delay, and with delay by matching the characteristic polynomial ``(z^2 + b1 z + b0)(z - r)``,
        which is linear in ``(kp, kd, r)``.
        """
        if (natural_frequency is None) == (crossover is None):
            raise ValueError("give natural_frequency or crossover")
        zeta = float(damping)
        if crossover is not None:
            wc = float(crossover)
            # |kd j w + kp| = w^2 at w = wc with kp = wn^2, kd = 2 zeta wn: solve for wn (monotonic in wn)
            lo, hi = 1e-9, 1e9
            for _ in range(200):
                wn = np.sqrt(lo * hi)
                if np.hypot(wn**2, 2 * zeta * wn * wc) < wc**2:
                    lo = wn
                else:
                    hi = wn
            natural_frequency = np.sqrt(lo * hi)
        wn = float(natural_frequency)
        if rate is None:
            kp, kd = wn**2, 2 * zeta * wn
        else:
            period = 1.0 / rate
            s = complex(-zeta * wn, wn * np.sqrt(max(0.0, 1 - zeta**2)))
            z1 = np.exp(s * period)
            z2 = np.conj(z1) if zeta < 1 else np.exp(complex(-zeta * wn - wn * np.sqrt(max(0.0, zeta**2 - 1)), 0) * period)
            b1, b0 = float(-(z1 + z2).real), float((z1 * z2).real)
            if int(delay) == 0:
                # det(zI - A + B K) = z^2 + (-2 + kd T + kp T^2 / 2) z + (1 - kd T + kp T^2 / 2)
                m = np.array([[period**2 / 2, period], [period**2 / 2, -period]])
                kp, kd = np.linalg.solve(m, [b1 + 2.0, b0 - 1.0])
            elif int(delay) == 1:
                # det(zI - [[A, B], [-K, 0]]) = z^3 - 2 z^2 + z + (kp T^2/2 + kd T) z + (kp T^2/2 - kd T)
                # = (z^2 + b1 z + b0)(z - r) = z^3 + (b1 - r) z^2 + (b0 - b1 r) z - b0 r
                t2, t1 = period**2 / 2, period
                m = np.array([[0.0, 0.0, 1.0], [t2, t1, b1], [t2, -t1, b0]])
                kp, kd, _ = np.linalg.solve(m, [b1 + 2.0, b0 - 1.0, 0.0])
            else:
                raise ValueError("from_bandwidth designs for a delay of 0 or 1 period")
        return cls(kp=np.full(n, float(kp)), kd=np.full(n, float(kd)))

    def sampled_report(self, rate, delay=0):
        """Per axis the sampled-data loop at ``rate`` [Hz] with ``delay`` periods (:func:`sampled_axis_report`),
        and ``stable`` for all axes."""
        axes = [sampled_axis_report(kp, kd, rate, delay) for kp, kd in zip(self.kp, self.kd)]
        return {"rate_hz": float(rate), "delay_periods": int(delay), "axes": axes, "stable": all(a["stable"] for a in axes),
                "phase_margin_deg": None if not all(a["stable"] for a in axes) else
                min(a["phase_margin_deg"] for a in axes)}

    def error_system(self):
        """The error dynamics as a python-control ``StateSpace``, state ``(e, e')`` (2n,)."""
        import control

        n = self.kp.size
        a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(self.kp), -np.diag(self.kd)]])
        return control.ss(a, np.zeros((2 * n, 1)), np.hstack([np.eye(n), np.zeros((n, n))]), np.zeros((n, 1)))

    def report(self):
        """Poles, damping ratios, natural frequencies and 2 % settling time of each axis.

        From the closed-form roots of ``s^2 + k_d s + k_p`` (the settling time by python-control's
        ``step_info`` on the axis's transfer function when the axis is stable and not too stiff
        for its time grid; otherwise the envelope estimate ``4 / (zeta w_n)``).
        """
        import control

        out = {"kp": self.kp.tolist(), "kd": self.kd.tolist(), "axes": []}
        for kp, kd in zip(self.kp, self.kd):
            poles = np.roots([1.0, kd, kp])
            wn = float(np.sqrt(kp))
            zeta = float(kd / (2 * wn))
            settling = 4.0 / max(zeta * wn, 1e-300) if zeta < 1 else 4.0 / max(np.min(np.abs(poles.real)), 1e-300)
            if 1e-6 < wn < 1e6:
                try:
                    info = control.step_info(control.tf([kp], [1.0, kd, kp]), SettlingTimeThreshold=0.02)
                    if np.isfinite(info["SettlingTime"]):
                        settling = float(info["SettlingTime"])
                except (ValueError, IndexError, ZeroDivisionError, np.linalg.LinAlgError):
                    pass
            out["axes"].append({"poles": [complex(p) for p in poles], "damping": zeta, "natural_frequency": wn,
                                "settling_time_s": float(settling)})
        out["settling_time_s"] = max(a["settling_time_s"] for a in out["axes"])
        out["poles"] = sorted({(round(p.real, 9), round(p.imag, 9)) for a in out["axes"] for p in a["poles"]})
        return out


def sampled_loop(kp, kd, rate, delay=0):
    """One axis of the computed-torque loop sampled with a zero-order hold: ``e'' = u``, ``u_k = -(kp e + kd e')``.

    The controller measures the actuators and their rates (it does not differentiate), so the
    sampled loop is state feedback ``K = [kp, kd]`` on the ZOH discretisation of the double
    integrator (python-control ``c2d``), optionally with ``delay`` whole periods of computation delay.

    Parameters
    ----------
    kp, kd : float
        [1/s^2], [1/s].
    rate : float
        Control rate [Hz].
    delay : int
        Periods between sampling and applying the effort (0: the simulated loop's, 1: a real
        controller that computes for one period).

    Returns
    -------
    closed : (n, n) ndarray
        Closed-loop transition matrix (poles are its eigenvalues).
    loop : control.TransferFunction
        The loop gain ``K (zI - A_d)^-1 B_d z^-delay`` (for margins).
    """
    import control

    period = 1.0 / rate
    plant = control.c2d(control.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), np.zeros((2, 1))), period,
                        "zoh")
    gain = np.array([[kp, kd]])
    a, b = np.asarray(plant.A), np.asarray(plant.B)
    loop = control.ss2tf(control.ss(a, b, gain, [[0.0]], period))
    z = control.tf([1.0, 0.0], [1.0], period)
    for _ in range(int(delay)):
        loop = loop / z
    # closed loop on the state (e, e', v_1 .. v_d), v_i the effort computed i periods ago:
    # x' = A x + B v_d (the oldest effort is the one applied), v_1' = -K x, v_i' = v_(i-1)
    d = int(delay)
    if d == 0:
        return a - b @ gain, loop
    closed = np.zeros((2 + d, 2 + d))
    closed[:2, :2] = a
    closed[:2, 1 + d:2 + d] = b
    closed[2, :2] = -gain
    for i in range(1, d):
        closed[2 + i, 1 + i] = 1.0
    return closed, loop


def sampled_axis_report(kp, kd, rate, delay=0):
    """Discrete poles, stability, equivalent damping and natural frequency, and margins of one sampled axis.

    Stability is decided from the closed-loop poles (``|z| < 1``): python-control's margins of a
    strongly unstable sampled loop can read as an infinite phase margin with a NaN crossover.
    Margins are reported for stable loops only.
    """
    import control

    closed, loop = sampled_loop(kp, kd, rate, delay)
    poles = np.linalg.eigvals(closed)
    stable = bool(np.all(np.abs(poles) < 1.0))
    period = 1.0 / rate
    nonzero = poles[np.abs(poles) > 1e-12]  # poles at z = 0 (a delay line) have no continuous equivalent
    s = np.log(nonzero.astype(complex)) / period  # the equivalent continuous poles
    wn = np.abs(s)
    zeta = np.where(wn > 0, -s.real / np.where(wn > 0, wn, 1.0), 1.0)
    dominant = int(np.argmax(np.abs(nonzero)))  # the slowest pole: the loop's bandwidth
    out = {"poles": [complex(p) for p in poles], "stable": stable, "spectral_radius": float(np.max(np.abs(poles))),
           "damping": float(np.min(zeta)), "natural_frequency": float(wn[dominant]),
           "gain_margin": None, "phase_margin_deg": None, "crossover_rad_s": None}
    if stable:
        with warnings.catch_warnings():  # scipy's root polish near a grazing crossover
            warnings.simplefilter("ignore", RuntimeWarning)
            gm, pm, _, _, wp, _ = control.stability_margins(loop)
        out.update(gain_margin=float(gm) if np.isfinite(gm) else None, phase_margin_deg=float(pm),
                   crossover_rad_s=float(wp))
    return out
