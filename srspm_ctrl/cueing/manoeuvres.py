"""A small library of vehicle manoeuvres, from a simple vehicle model, as telemetry at the driver's head.

The vehicle frame has x forward, y left, z up. The **car** is a point on its path: speed ``v(t)``, heading
``psi(t)`` of the path; its acceleration in its own frame is ``(dv/dt, v dpsi/dt, 0)``, its angular velocity
``(0, 0, dpsi/dt)`` (the body's roll and pitch on its suspension are left out), so the specific force at the
head is ``(dv/dt, v dpsi/dt, g)``. The **aircraft** accelerates along the runway, then rotates nose up at a
constant rate; its specific force is the acceleration minus gravity seen in the pitched body frame. Every
manoeuvre starts and ends with a second at rest (or at constant speed), sampled at 100 Hz, its profiles smooth
(jerk-limited by cosine blends) so that their derivatives are what a vehicle could do.

- ``lane_change``: 3.5 m to the left over 50 m at 20 m/s (a cosine-blended lateral offset);
- ``braking``: from 20 m/s to a stop at 6 m/s^2, the deceleration blended in and out over 0.5 s;
- ``slalom``: three periods 36 m long at 12 m/s, about 4 m/s^2 sideways (heading swung by 9 deg);
- ``take_off``: the last 8 s of a take-off roll at 2.5 m/s^2, then rotation to 10 deg nose up at 3 deg/s.
"""

import numpy as np

from ..errors import InputError
from .telemetry import GRAVITY, Telemetry

__all__ = ["MANOEUVRES", "manoeuvre", "car_telemetry", "aircraft_telemetry", "blend", "braking", "lane_change",
           "path_heading", "slalom", "speed_profile", "RATE"]

RATE = 100.0
"""[Hz] of the shipped manoeuvres."""


def blend(t, start, length):
    """0 before ``start``, 1 after ``start + length``, a cosine in between (continuous slope)."""
    s = np.clip((t - start) / length, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * s)


def car_telemetry(t, speed, heading, name):
    """The telemetry of a car following a path: speed ``v`` [m/s] and heading ``psi`` [rad] sampled at ``t``."""
    dv = np.gradient(speed, t)
    rate = np.gradient(heading, t)
    force = np.column_stack([dv, speed * rate, np.full_like(t, GRAVITY)])
    omega = np.column_stack([np.zeros_like(t), np.zeros_like(t), rate])
    return Telemetry(t, force, omega, name, f"manoeuvre {name}")


def path_heading(x, offset):
    """The heading [rad] of a path at distances ``x`` [m] whose lateral offset is ``offset(x)`` [m]."""
    return np.arctan(np.gradient(offset, x))


def speed_profile(t, v0, acceleration):
    """The speed [m/s] of a car starting at ``v0`` under ``acceleration(t)`` (trapezoids), never negative."""
    gained = np.concatenate([[0.0], np.cumsum(0.5 * (acceleration[1:] + acceleration[:-1]) * np.diff(t))])
    return np.maximum(v0 + gained, 0.0)


def aircraft_telemetry(t, acceleration, pitch, name, source=None):
    """An aircraft accelerating along the runway at ``acceleration(t)`` [m/s^2] while pitched ``pitch(t)`` [rad]
    nose up: the acceleration minus gravity seen in the pitched body (``R_y(-pitch)``)."""
    c, s = np.cos(pitch), np.sin(pitch)
    force = np.column_stack([c * acceleration + s * GRAVITY, np.zeros_like(t), -s * acceleration + c * GRAVITY])
    omega = np.column_stack([np.zeros_like(t), -np.gradient(pitch, t), np.zeros_like(t)])
    return Telemetry(t, force, omega, name, source or f"manoeuvre {name}")


def lane_change(speed=20.0, offset=3.5, length=50.0, start=20.0, duration=5.0, name="lane_change"):
    """``offset`` [m] to the left over ``length`` [m] from ``start`` [m], at ``speed`` [m/s]."""
    t = np.arange(0.0, duration + 1e-9, 1.0 / RATE)
    x = speed * t
    return car_telemetry(t, np.full_like(t, speed), path_heading(x, offset * blend(x, start, length)), name)


def braking(v0=20.0, deceleration=6.0, ramp=0.5, name="braking"):
    """From ``v0`` [m/s] to a stop at ``deceleration`` [m/s^2], blended in and out over ``ramp`` [s]."""
    hold = v0 / deceleration - ramp  # the speed lost in the two half-ramps equals deceleration * ramp
    t = np.arange(0.0, 1.0 + hold + 2 * ramp + 1.5 + 1e-9, 1.0 / RATE)
    a = -deceleration * (blend(t, 1.0, ramp) - blend(t, 1.0 + ramp + hold, ramp))
    return car_telemetry(t, speed_profile(t, v0, a), np.zeros_like(t), name)


def slalom(speed=12.0, wavelength=36.0, peak=4.0, start=12.0, name="slalom"):
    """Three periods ``wavelength`` [m] long at ``speed`` [m/s], ``peak`` [m/s^2] sideways at most."""
    t = np.arange(0.0, (2 * start + 3 * wavelength) / speed + 1e-9, 1.0 / RATE)
    x = speed * t
    k = 2 * np.pi / wavelength
    swing = peak / (speed ** 2 * k)  # the heading's amplitude [rad]
    window = blend(x, start, wavelength / 2) * (1 - blend(x, start + 2.5 * wavelength, wavelength / 2))
    return car_telemetry(t, np.full_like(t, speed), swing * np.sin(k * (x - start)) * window, name)


def _take_off():
    t = np.arange(0.0, 13.0 + 1e-9, 1.0 / RATE)
    accel = 2.5 * (1 - blend(t, 9.5, 1.0))  # the roll's acceleration, eased off after lift-off
    rotate_start, rate = 8.0, np.radians(3.0)
    pitch = np.radians(10.0) * blend(t, rotate_start, np.radians(10.0) / rate)  # 0 -> 10 deg, 3 deg/s on average
    return aircraft_telemetry(t, accel, pitch, "take_off")


MANOEUVRES = {"lane_change": lane_change, "braking": braking, "slalom": slalom, "take_off": _take_off}
"""The shipped manoeuvres by name (see the module's table)."""


def manoeuvre(name):
    """A shipped manoeuvre's telemetry (:data:`MANOEUVRES`)."""
    if name not in MANOEUVRES:
        raise InputError(f"unknown manoeuvre {name!r} (shipped: {', '.join(MANOEUVRES)})", argument="manoeuvre")
    return MANOEUVRES[name]()
