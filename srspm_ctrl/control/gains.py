"""PD gains of a linearised error dynamics, and what python-control says about them."""

from dataclasses import dataclass

import numpy as np

__all__ = ["Gains"]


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
