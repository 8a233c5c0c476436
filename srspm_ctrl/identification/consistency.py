"""The physically consistent estimate: standard parameters that fit as well as the weighted least squares do.

Each body's pseudo-inertia ``[[tr(I_o)/2 1 - I_o, h], [h', m]]`` positive definite, rotor inertias and friction
coefficients non-negative: a semidefinite program (cvxpy with Clarabel) on the QR-reduced problem, what the
log cannot see pulled towards the nominal model. And the model file of the estimate (its ``bodies`` section).
"""

import time
import warnings
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..errors import InputError, SrspmError
from .least_squares import RANK_TOLERANCE

__all__ = ["BodyBound", "KNOWN_TO", "KEPT_DECADES", "ellipsoid_matrix"]


def _pseudo_inertia_map():
    """``vec(J) = A p`` (16, 10): the pseudo-inertia ``[[tr(I_o)/2 1 - I_o, h], [h', m]]`` of a body's standard
    parameters ``(m, h_x, h_y, h_z, xx, xy, xz, yy, yz, zz)`` (column-major ``vec``)."""
    a = np.zeros((4, 4, 10))
    inertia = {(0, 0): 4, (0, 1): 5, (0, 2): 6, (1, 1): 7, (1, 2): 8, (2, 2): 9}
    for (i, j), col in inertia.items():
        a[i, j, col] -= 1.0
        if i != j:
            a[j, i, col] -= 1.0
    for i in range(3):
        for col in (4, 7, 9):  # tr(I_o) / 2 on the diagonal
            a[i, i, col] += 0.5
        a[i, 3, 1 + i] = a[3, i, 1 + i] = 1.0
    a[3, 3, 0] = 1.0
    return a.reshape(16, 10, order="F")


_PSEUDO_INERTIA = _pseudo_inertia_map()


@dataclass
class _Reduced:
    """The weighted least-squares problem reduced by QR, in the nominal parameters' units ``u = p / reference``.

    ``|r_p u - z|^2`` is the weighted fit (up to a constant) over the efforts' norm, ``r_p = U S V'``; ``u_ls``
    its least-squares solution in the directions the log sees (singular values above ``RANK_TOLERANCE`` of
    the largest); ``pull`` the weight of ``|u - u_nominal|^2``: 1e-4 of the weakest seen direction's.
    """

    r_p: np.ndarray
    z: np.ndarray
    reference: np.ndarray
    singular: np.ndarray
    right_t: np.ndarray
    u_ls: np.ndarray
    pull: float
    noise: float
    constrained: list
    fixed: list
    nonnegative: list


def _scales(model, nominal):
    """Each standard parameter's physical size (n_p,): the units ``u = p / scale`` of the consistent estimate.

    Per body its nominal mass ``m``, its largest inertia about its origin ``I``, first moments ``m L`` with
    ``L = sqrt(I / m)`` (how far its mass reaches) and every inertia entry ``I`` (a product of inertia a
    symmetric body does not have is still measured against the body's size); per actuator its nominal
    coefficients, the Stribeck peak and the offset against its Coulomb friction. A zero nominal number
    is no scale: a centre of mass 0.35 m up on a cabin whose nominal one is at its origin is 0.9 of this
    scale, and would be 550 of the nominal numbers' largest thousandth.
    """
    names = model.parameter_names()
    index = {name: k for k, name in enumerate(names)}
    scale = np.abs(np.asarray(nominal, dtype=float)).copy()
    for body in model.system.bodies:
        k = index[f"{body.name}.mass"]
        mass = max(abs(float(nominal[k])), 1e-9)
        inertia = max(float(np.max(np.abs(nominal[[k + 4, k + 7, k + 9]]))), 1e-12)
        scale[k] = mass
        scale[k + 1:k + 4] = mass * np.sqrt(inertia / mass)
        scale[k + 4:k + 10] = inertia
    for i in range(model.n_actuators):
        coulomb = f"actuator{i + 1}.coulomb"
        for key in ("stribeck", "offset"):
            name = f"actuator{i + 1}.{key}"
            if name in index and coulomb in index:
                scale[index[name]] = max(scale[index[name]], abs(float(nominal[index[coulomb]])))
    return np.maximum(scale, 1e-9 * max(float(np.max(scale)), 1e-300))


def _reduced(model, y, tau, weights, nominal, estimate=None, regularisation=1e-4):
    names = model.parameter_names()
    n_p = len(names)
    reference = _scales(model, nominal)
    weighted = y * (weights / np.mean(weights))[:, None]
    target = tau * weights / np.mean(weights)
    size = np.linalg.norm(target)
    _, r = np.linalg.qr(np.hstack([weighted * reference / size, target[:, None] / size]), mode="reduced")
    r_p, z = r[:n_p + 1, :n_p], r[:n_p + 1, n_p]
    left, singular, right_t = np.linalg.svd(r_p, full_matrices=False)
    seen = singular > RANK_TOLERANCE * singular[0]
    u_ls = right_t[seen].T @ ((left[:, seen].T @ z) / singular[seen])
    if estimate is not None:  # another estimate of the base parameters: the same seen directions, its values
        combination, beta = estimate
        u_ls = np.linalg.lstsq(combination * reference, beta, rcond=None)[0]  # the least-norm u: seen directions
    norms = np.linalg.norm(r_p, axis=0)
    index = {name: k for k, name in enumerate(names)}
    constrained, fixed = [], []
    for body in model.system.bodies:
        k = index[f"{body.name}.mass"]
        # a body the efforts do not see at all keeps its numbers; every other one is held physical
        (fixed if norms[k:k + 10].max() <= 1e-12 * norms.max() else constrained).append(k)
    nonnegative = [k for k, name in enumerate(names) if name.startswith("actuator")
                   and name.rsplit(".", 1)[1] in ("rotor_inertia", "coulomb", "stribeck", "viscous")]
    # the residual per row, in the fit's units: |r[n_p, n_p]| is the residual's norm (QR of [W Y, W tau])
    noise = abs(float(r[n_p, n_p])) / np.sqrt(max(len(target) - int(seen.sum()), 1)) if r.shape[0] > n_p else 0.0
    return _Reduced(r_p, z, reference, singular, right_t, u_ls, regularisation * float(singular[seen][-1]) ** 2,
                    noise, constrained, fixed, nonnegative)


KNOWN_TO = 10.0
"""The physically consistent estimate first keeps the least-squares value of every direction whose standard
deviation is below ``1 / KNOWN_TO`` of the nominal parameters' size: singular value above ``KNOWN_TO`` times the
residual's per row."""


PRIOR_SCALES = 1.0
"""The consistent estimate's completion holds the nominal numbers known to within this many of each parameter's
scale (``_scales``): a direction the log knows better keeps nearer its least-squares value."""

KEPT_DECADES = 4
"""Then a decade fewer at a time, this many times at most, until a physical completion exists."""


class BodyBound(NamedTuple):
    """A user's bounds on one identified body (:func:`body_bounds`).

    Attributes
    ----------
    k : int
        The body's ``mass`` column in the standard parameters.
    mass : (lo, hi) or None
        Its mass range [kg].
    com_min, com_max : (3,) ndarray or None
        A box its centre of mass stays in [m, from the body's origin in its axes].
    ellipsoid : (center (3,) ndarray, semi_axes (3,) ndarray) or None
        An ellipsoid (axes along the body's) that holds all of its mass [m].
    """

    k: int
    mass: tuple = None
    com_min: np.ndarray = None
    com_max: np.ndarray = None
    ellipsoid: tuple = None


BOUND_KEYS = ("mass", "com_min", "com_max", "ellipsoid")


def body_bounds(model, bounds):
    """A user's bounds on the identified bodies, checked.

    Parameters
    ----------
    model : Model
    bounds : dict or None
        ``{body: {"mass": [lo, hi], "com_min": [x, y, z], "com_max": [x, y, z], "ellipsoid": {"center": [x, y,
        z], "semi_axes": [a, b, c]}}}``, any of them per body: its mass range [kg], a box its centre of mass stays
        in and an ellipsoid all of its mass lies in (Wensing's bounding ellipsoid, the tightest of the three: it
        bounds the centre of mass and the inertia) [m, from the body's origin, along its axes, as the ``bodies``
        section of a model file gives them].

    Returns
    -------
    list of BodyBound

    Raises
    ------
    InputError
        An unknown body or key, or a range that is empty (the argument ``bounds.<body>.<key>`` named).
    """
    if not bounds:
        return []
    if not isinstance(bounds, dict):
        raise InputError(f"expected a mapping of body names, got {type(bounds).__name__}", argument="bounds")
    names = model.parameter_names()
    bodies = [b.name for b in model.system.bodies]
    checked = []
    for body, entry in bounds.items():
        where = f"bounds.{body}"
        if body not in bodies:
            raise InputError(f"no body {body!r} in model {model.spec.name!r}; its bodies: {', '.join(bodies)}",
                             argument=where)
        if not isinstance(entry, dict) or not entry or set(entry) - set(BOUND_KEYS):
            raise InputError("expected a mapping of mass: [lo, hi], com_min: [x, y, z], com_max: [x, y, z], "
                             "ellipsoid: {center: [x, y, z], semi_axes: [a, b, c]}", argument=where)
        mass = entry.get("mass")
        if mass is not None:
            mass = _numbers(mass, 2, f"{where}.mass")
            if not 0 < mass[0] < mass[1]:
                raise InputError(f"expected 0 < lo < hi [kg], got {list(mass)}", argument=f"{where}.mass")
        low = None if entry.get("com_min") is None else _numbers(entry["com_min"], 3, f"{where}.com_min")
        high = None if entry.get("com_max") is None else _numbers(entry["com_max"], 3, f"{where}.com_max")
        if low is not None and high is not None and not np.all(low < high):
            raise InputError(f"expected com_min below com_max on every axis, got {list(low)} and {list(high)}",
                             argument=f"{where}.com_min")
        checked.append(BodyBound(names.index(f"{body}.mass"), None if mass is None else tuple(mass), low, high,
                                 _ellipsoid(entry.get("ellipsoid"), f"{where}.ellipsoid")))
    return checked


def _ellipsoid(value, where):
    """``(center, semi_axes)`` of a bound's ``ellipsoid`` entry, checked (None without one)."""
    if value is None:
        return None
    if not isinstance(value, dict) or set(value) != {"center", "semi_axes"}:
        raise InputError("expected a mapping of center: [x, y, z] and semi_axes: [a, b, c] [m]", argument=where)
    center = _numbers(value["center"], 3, f"{where}.center")
    semi = _numbers(value["semi_axes"], 3, f"{where}.semi_axes")
    if not np.all(semi > 0):
        raise InputError(f"expected three positive semi-axes [m], got {list(semi)}", argument=f"{where}.semi_axes")
    return center, semi


def ellipsoid_matrix(center, semi_axes):
    """``Q`` (4, 4) of an ellipsoid, such that ``tr(J Q) >= 0`` holds for every mass distribution inside it.

    ``tr(J Q) = integral of 1 - (r - c)' S^-1 (r - c) dm`` for the pseudo-inertia ``J = integral of [r; 1][r; 1]'
    dm`` and ``S = diag(semi_axes^2)``: positive when all the mass lies inside, and with ``J`` positive
    semidefinite the condition is also sufficient for some such distribution to exist (Wensing, Kim and
    Slotine, "Linear matrix inequalities for physically consistent inertial parameter identification: a
    statistical perspective on the mass distribution", IEEE RA-L 3(1), 2018).
    """
    center = np.asarray(center, dtype=float)
    inverse = np.diag(1.0 / np.asarray(semi_axes, dtype=float) ** 2)
    q = np.empty((4, 4))
    q[:3, :3] = -inverse
    q[:3, 3] = q[3, :3] = inverse @ center
    q[3, 3] = 1.0 - center @ inverse @ center
    return q


def ellipsoid_row(center, semi_axes):
    """``a`` (10,) with ``a @ p = tr(J(p) Q)`` for a body's standard parameters ``p`` (:func:`ellipsoid_matrix`)."""
    return ellipsoid_matrix(center, semi_axes).ravel(order="F") @ _PSEUDO_INERTIA


def _numbers(value, length, where):
    try:
        out = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        out = np.zeros(0)
    if out.shape != (length,) or not np.all(np.isfinite(out)):
        raise InputError(f"expected {length} numbers, got {value!r}", argument=where)
    return out


def active_bounds(model, bounds, parameters, tolerance=1e-4):
    """The bounds the consistent estimate rests on, within ``tolerance`` of their value (``body.mass >= lo``,
    ``body.com_z <= hi``, ...)."""
    names = model.parameter_names()
    active = []
    for k, mass, low, high, ellipsoid in bounds:
        body, m = names[k].rsplit(".", 1)[0], float(parameters[k])
        near = (lambda value, limit: abs(value - limit) <= tolerance * max(abs(limit), 1e-3))
        if mass is not None:
            active += [f"{body}.mass {op} {limit:g}" for op, limit in ((">=", mass[0]), ("<=", mass[1]))
                       if near(m, limit)]
        com = parameters[k + 1:k + 4] / m
        for op, limits in ((">=", low), ("<=", high)):
            if limits is not None:
                active += [f"{body}.com_{'xyz'[axis]} {op} {limit:g}" for axis, limit in enumerate(limits)
                           if near(com[axis], limit)]
        if ellipsoid is not None and ellipsoid_row(*ellipsoid) @ parameters[k:k + 10] <= tolerance * m:
            active.append(f"{body} on its bounding ellipsoid (some of its mass at the surface)")
    return active


def _consistent_lmi(problem, nominal, bounds=()):
    """The physically consistent estimate as semidefinite programs (``cvxpy`` with Clarabel).

    Keep the least-squares value of every direction the log sees well and choose the rest so that each
    body's pseudo-inertia is at least 1e-6 of its nominal mass times the identity and the coefficients are
    non-negative, as near as they can be to what the log says of them: in the singular basis of the fit,
    each remaining direction the log sees is drawn to its least-squares value with the weight of its
    information (its singular value squared), each it cannot see to the nominal numbers with the weight
    ``pull`` (so only the split of what the log cannot see is the nominal model's). "Well" starts at every
    direction the log knows to a tenth of the nominal numbers' size (``KNOWN_TO``: a singular value at least
    ten times the residual per row) and drops the weakest decade by decade (``KEPT_DECADES``) until such a
    completion exists: the weakest directions are the noisiest, and a noisy least-squares value kept exactly
    is what makes a body unphysical. The directions kept are then the least squares' exactly, whatever the
    solver's tolerance. Drawing the others to the nominal numbers instead (in the nominal numbers' units)
    made a model 20 times worse on a held-out log when the nominal machine was far from the true one (a
    150 kg cabin that was 235 kg with its centre of mass 0.35 m up: 3.9 % against 0.21 %, the true model's
    0.16 %). Only if none is feasible does the fit give way as a whole (the least-squares objective under
    the same constraints).

    Returns
    -------
    (p (n_p,), solve_s, solver) with ``solver`` saying which stage answered.
    """
    import cvxpy as cp

    n_p = len(nominal)
    u_nominal = nominal / problem.reference

    def solve(u, objective):
        p = cp.multiply(problem.reference, u)
        constraints = [p[k:k + 10] == nominal[k:k + 10] for k in problem.fixed]
        for k in problem.constrained:
            pseudo = cp.reshape(_PSEUDO_INERTIA @ p[k:k + 10], (4, 4), order="F")  # symmetric by construction
            constraints.append(pseudo >> 1e-6 * max(float(nominal[k]), 1e-3) * np.eye(4))
        constraints += [p[k] >= 0 for k in problem.nonnegative]
        for k, mass, low, high, ellipsoid in bounds:
            if k in problem.fixed:  # a body the log does not see keeps its numbers
                continue
            if ellipsoid is not None:
                constraints.append(ellipsoid_row(*ellipsoid) @ p[k:k + 10] >= 0)
            if mass is not None:
                constraints += [p[k] >= mass[0], p[k] <= mass[1]]
            if low is not None:
                constraints.append(p[k + 1:k + 4] >= low * p[k])  # h = m c with c >= low
            if high is not None:
                constraints.append(p[k + 1:k + 4] <= high * p[k])
        program = cp.Problem(cp.Minimize(objective), constraints)
        try:
            with warnings.catch_warnings():  # an inaccurate solution is refused below, not warned of
                warnings.simplefilter("ignore", UserWarning)
                program.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            return None
        if program.status != "optimal":
            return None
        return np.asarray(p.value, dtype=float).ravel()

    began = time.perf_counter()
    coefficients = problem.right_t @ problem.u_ls  # u_ls in the singular basis
    # the directions kept first: those whose least-squares value the log knows to a tenth of the nominal
    # numbers' size (standard deviation noise / sigma_i in the units u); fewer, a decade at a time
    first = max(RANK_TOLERANCE, KNOWN_TO * problem.noise / problem.singular[0])
    seen = problem.singular > RANK_TOLERANCE * problem.singular[0]
    # what each direction is drawn to when not kept: its least-squares value with the weight of its information
    # (sigma_i / noise)^2 and the nominal numbers with the weight of a prior of one scale (PRIOR_SCALES)
    information = np.where(seen, (problem.singular / max(problem.noise, 1e-300)) ** 2, 0.0)
    prior = 1.0 / PRIOR_SCALES ** 2
    drawn_to = (information * coefficients + prior * (problem.right_t @ u_nominal)) / (information + prior)
    strength = information + prior
    for fraction in [first * 10.0 ** k for k in range(KEPT_DECADES)]:
        kept = problem.singular > fraction * problem.singular[0]
        rest = problem.right_t[~kept].T
        if not rest.shape[1]:
            continue
        n = cp.Variable(rest.shape[1])
        u = problem.right_t[kept].T @ coefficients[kept] + rest @ n
        weight = np.sqrt(np.maximum(strength[~kept] / strength[~kept].max(), 1e-6))  # a scale the solver takes
        found = solve(u, cp.sum_squares(cp.multiply(weight, n - drawn_to[~kept])))
        if found is not None:
            return found, time.perf_counter() - began, (f"clarabel (LMI; {int(kept.sum())} directions above "
                                                         f"{fraction:g} of the strongest kept)")
    u = cp.Variable(n_p)
    unseen = problem.right_t[problem.singular <= RANK_TOLERANCE * problem.singular[0]]
    found = solve(u, cp.sum_squares(problem.r_p @ (u - problem.u_ls))
                  + problem.pull * cp.sum_squares(unseen @ (u - u_nominal)))
    if found is None:
        raise SrspmError("the physically consistent estimate failed (Clarabel found no physical parameters"
                         + (" within the bounds given: are they the machine's?)" if bounds else ")"))
    return found, time.perf_counter() - began, "clarabel (LMI, the whole fit)"


def _consistent(model, y, tau, weights, nominal, estimate=None, bounds=()):
    """The physically consistent standard parameters, the solver's time and its name.

    ``estimate`` ``(combination (r, n_p), beta (r,))``: the base parameters' estimate to keep where the log
    sees well (default the weighted least squares' of ``y`` and ``tau``; a bias-compensated one otherwise).
    ``bounds``: :func:`body_bounds`' list, held too.
    """
    return _consistent_lmi(_reduced(model, y, tau, weights, nominal, estimate), nominal, bounds)


def _body_section(model, parameters):
    """The ``bodies`` section of standard parameters: per body mass, COM from its origin and inertia about the COM."""
    names = model.parameter_names()
    index = {name: k for k, name in enumerate(names)}
    section = {}
    for body in model.system.bodies:
        k = index[f"{body.name}.mass"]
        m, h = parameters[k], parameters[k + 1:k + 4]
        xx, xy, xz, yy, yz, zz = parameters[k + 4:k + 10]
        c = h / m
        about_origin = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        about_com = about_origin - m * (c @ c * np.eye(3) - np.outer(c, c))
        section[body.name] = {"mass": float(m), "com": [float(v) for v in c],
                              "inertia": [float(about_com[i, j]) for i, j in
                                          ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))]}
    return section


def _identified_spec(model, parameters, stribeck_velocity=None):
    """The identified model: the nominal file with every body's parameters and each actuator's coefficients.

    ``stribeck_velocity`` [m/s or rad/s]: the peak's velocity the fit used (None: the fit had no peak).
    """
    from ..spec.model_spec import ModelSpec

    data = model.spec.to_dict()
    data["name"] = f"{model.spec.name}_identified"
    data["description"] = f"{model.spec.name} with inertial and friction parameters identified from a log"
    data["source"] = "srspm-ctrl identify (identification.json gives the log, the fit and each estimate)"
    data["bodies"] = _body_section(model, parameters)
    act = model.actuation
    if act.present:
        names = model.parameter_names()
        per = {key: np.array([parameters[names.index(f"actuator{i + 1}.{key}")] for i in range(model.n_actuators)])
               for key in ("rotor_inertia", "coulomb", "stribeck", "viscous", "offset")}
        section = data["actuators"]
        section["effort_offset"] = [float(v) for v in per["offset"]]
        if act.has_rotor:
            section["rotor_inertia"] = [float(v) for v in per["rotor_inertia"] / act.gain ** 2]
        section["friction"]["coulomb"] = [float(v) for v in per["coulomb"]]
        section["friction"]["viscous"] = [float(v) for v in per["viscous"]]
        if stribeck_velocity is not None and np.any(per["stribeck"] > 0):
            section["friction"]["static"] = [float(c + max(p, 0.0)) for c, p in zip(per["coulomb"], per["stribeck"])]
            section["friction"]["stribeck_velocity"] = float(stribeck_velocity)
        else:  # no peak in the fit: none in the identified model
            section["friction"]["static"] = None
            section["friction"]["stribeck_velocity"] = None
    return ModelSpec.from_dict(data)
