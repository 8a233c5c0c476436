"""The actuator-space free fall as a compiled loop: root tracking inside the Runge-Kutta stages.

The state is the actuators ``y = (theta, thetadot)``. At every stage the pose comes from the
pose Newton on the closed-form IK (:class:`~srspm_ctrl.dynamics.kinematics.PoseNewton`, a few
guarded steps warm-started from the previous stage's pose), then ``xdot = J^-1 thetadot``, the
task-space forward dynamics and ``thetaddot = J xddot + Jdot xdot``: the extended model mapped to
actuator space, exactly, as the Python root tracker integrates it. One compiled call takes the
step attempts until one step is accepted, with the same step-size controller as every other loop.

The gain-type singularity is checked as the Python root tracker checks it, by ``rcond(J_d)`` of
the actuator mapping's dependent-coordinate Jacobian (compiled ``J_d``, one SVD): far from the
threshold at each accepted state, and below ``HANDOVER`` times it at every stage each attempt
evaluates, in order, so the run stops at the same stage and the same time. A stage whose Newton
does not converge, or a pose that leaves the model's limits, hands the rest of the run to the
Python root tracker (:class:`~srspm_ctrl.simulation.free_fall.NewtonRootTrackingRhs`) from the
start of that step.
"""

import functools

import casadi as ca
import numpy as np

from ..build.codegen import compile_functions, selection_key
from ..core.casadi_tools import BufferedFunction
from ..dynamics.checks import conditioning
from ..dynamics.kinematics import NEWTON, unrolled_newton
from ..errors import SingularityError
from .integrators import TABLEAUS, IntegrationResult, rk_stages, step_collapsed, stepper_layout

__all__ = ["compiled_actuator_fall", "HANDOVER", "fall_layout"]

HANDOVER = 2.0  # the compiled loop hands over when rcond(J_d) < HANDOVER * threshold
_ATTEMPTS = 6  # step attempts per compiled call (it returns after the first accepted step)
_FK_FAILED = 3.0


def fall_layout(model):
    """The loop's state: the stepping state of ``y = (theta, thetadot)``, a flag set when this call accepted
    a step, and the pose ``x`` at ``y`` (the next stage's Newton warm start)."""
    return stepper_layout(2 * model.n_actuators, extra=[("accepted", 1), ("x", model.n_task)])


def _stage_rhs(model, tol, newton_steps):
    """``(y, x_guess) -> (ydot, x, residual)``: one stage of the actuator-space dynamics, pose by guarded Newton."""
    tf = model.task_functions
    n, m = model.n_task, model.n_actuators
    y, guess = ca.MX.sym("y", 2 * m), ca.MX.sym("x_guess", n)
    theta, thetad = y[:m], y[m:]
    x, _, _ = unrolled_newton(tf["fk_residual"], tf["fk_step"], tol, theta, guess, newton_steps)
    jac = tf["actuator_jacobian"](x)
    xdot = ca.solve(jac, thetad)
    xddot = tf["forward_dynamics"](x, xdot, ca.DM.zeros(m))
    thetadd = jac @ xddot + tf["actuator_bias"](x, xdot)
    return ca.Function("actuator_stage", [y, guess], [ca.vertcat(thetad, thetadd), x, tf["fk_residual"](theta, x)],
                       ["y", "x_guess"], ["ydot", "x", "residual"])


def _attempt_function(model, integrator, tol, newton_steps):
    """One guarded step attempt ``(z, t_out) -> (z_next, stage_theta, stage_x, h_try)`` (MX).

    ``z`` as :func:`fall_layout`; an attempt with ``t >= t_out``,
    a bad status or ``accepted = 1`` changes nothing. Status ``_FK_FAILED`` when a stage's Newton did
    not converge (the step is not taken). ``stage_theta`` (m, stages) and ``stage_x`` (n, stages)
    are the actuators and poses where the stages were evaluated, at ``t + c_i h_try``.
    """
    stage = _stage_rhs(model, tol, newton_steps)
    m = model.n_actuators
    layout = fall_layout(model)
    z = ca.MX.sym("z", layout.size)
    t_out = ca.MX.sym("t_out")
    zs = layout.unpack(z)
    t, h, status, y, x = zs["t"], zs["h"], zs["status"], zs["y"], zs["x"]
    h_try = ca.fmin(h, t_out - t)

    def pose_stage(_, yi, carry):  # the pose Newton warm-started from the previous stage's pose
        kdot, pose, residual = stage(yi, carry[0])
        return kdot, (pose, ca.fmax(carry[1], residual))

    y_next, err, stages = rk_stages(integrator.method, pose_stage, t, y, h_try, carry=(x, 0))
    guess, worst = stages[-1][2]
    thetas = [yi[:m] for _, yi, _ in stages]
    poses = [carry[0] for _, _, carry in stages]
    accept, t_new, h_new, _ = integrator.step_control(t, t_out, h, h_try, y, y_next, err)
    _, x_new, residual_new = stage(y_next, guess)  # the pose at the new state: the next step's warm start
    failed = ca.logic_or(worst > tol, ca.logic_and(accept, residual_new > tol))
    taken = ca.logic_and(accept, 1 - failed)
    collapsed = ca.logic_and(ca.logic_not(accept), step_collapsed(h_new, t))
    stepped = layout.pack(
        t=ca.if_else(failed, t, t_new), h=ca.if_else(failed, h, h_new), steps=zs["steps"] + taken,
        rejected=zs["rejected"] + ca.logic_and(1 - accept, 1 - failed),
        status=ca.if_else(failed, _FK_FAILED, ca.if_else(collapsed, integrator.STATUS_COLLAPSED, status)),
        y=ca.if_else(taken, y_next, y), accepted=taken, x=ca.if_else(taken, x_new, x))
    core = ca.Function("actuator_attempt_core", [z, t_out],
                       [stepped, ca.horzcat(*thetas), ca.horzcat(*poses), h_try])
    # everything an attempt computes sits inside the switch: an inactive attempt costs nothing
    z_s, t_s = ca.MX.sym("z", z.numel()), ca.MX.sym("t_out")
    outs = core(z_s, t_s)
    flat = ca.vertcat(*[ca.vec(o) for o in outs])
    chosen = ca.if_else(_active(layout, z_s, t_s, integrator), flat, ca.vertcat(z_s, ca.DM.zeros(flat.numel() - z.numel())),
                        True)
    sizes = np.cumsum([0] + [o.numel() for o in outs])
    parts = [ca.reshape(chosen[sizes[i]:sizes[i + 1]], outs[i].size1(), outs[i].size2()) for i in range(len(outs))]
    return ca.Function("actuator_attempt", [z_s, t_s], parts, ["z", "t_out"], ["z_next", "stage_theta", "stage_x",
                                                                               "h_try"])


def _active(layout, z, t_out, integrator):
    """An attempt runs while ``t < t_out``, the status is OK and no step was accepted in this call."""
    zs = layout.unpack(z)
    return ca.logic_and(ca.logic_and(zs["t"] < t_out, zs["status"] == integrator.STATUS_OK), zs["accepted"] == 0)


def _step_function(attempt):
    """``(z, t_out) -> z``: attempts until one step is accepted (or ``t_out`` is reached)."""
    z, t_out = ca.MX.sym("z", attempt.size1_in(0)), ca.MX.sym("t_out")
    first = ca.Function("actuator_attempt_state", [z, t_out], [attempt(z, t_out)[0]])
    out = first.mapaccum("actuator_attempts", _ATTEMPTS)(z, t_out)[:, -1]
    return ca.Function("actuator_fall_step", [z, t_out], [out], ["z", "t_out"], ["z_next"])


def _dependent_jacobian(model):
    """``(x) -> J_d`` of the actuator mapping at the extended coordinates of pose ``x`` (closed-form IK)."""
    x = ca.SX.sym("x", model.n_task)
    jd = model.actuator.functions["dependent_jacobian"](model.task_functions["inverse_kinematics"](x))
    return ca.Function("actuator_dependent_jacobian", [x], [ca.densify(jd)], ["x"], ["J_d"])


@functools.lru_cache(maxsize=16)
def compiled_actuator_fall(model, integrator_key, tol, max_iter, selection):
    """The compiled step loop, ``J_d`` and pose margins of a model (built once per model, integrator and Newton settings).

    Each stage takes at most ``min(NEWTON.warm_steps, max_iter)`` Newton steps; a stage that needs
    more is handed to the Python tracker, which honours ``max_iter`` itself.

    Returns
    -------
    step : BufferedFunction
        ``(z, t_out) -> z_next``: attempts until one is accepted.
    attempt : BufferedFunction
        ``(z, t_out) -> (z_next, stage_theta, stage_x, h_try)``: one attempt and where its stages were.
    jacobian : BufferedFunction
        ``x -> J_d`` (dense, column-major).
    margin : BufferedFunction
        ``x -> 1`` when the pose is within reach and limits.
    compiled : bool
    """
    from .integrators import AdaptiveRK

    method, rtol, atol = integrator_key
    integrator = AdaptiveRK(method, rtol=rtol, atol=atol)
    attempt = _attempt_function(model, integrator, tol, max(0, min(NEWTON.warm_steps, max_iter)))
    step = _step_function(attempt)
    x = ca.SX.sym("x", model.n_task)
    margin = ca.Function("actuator_pose_ok", [x], [model.pose_ok_expression(x)], ["x"], ["ok"])
    jd = _dependent_jacobian(model)
    lib = compile_functions([step, attempt, jd, margin], f"actuator_fall_{model.spec.name}_{method}",
                            spec_digest=model.spec.digest() + f"{rtol}{atol}{tol}{max_iter}")
    return (BufferedFunction(lib[step.name()]), BufferedFunction(lib[attempt.name()]),
            BufferedFunction(lib[jd.name()]), BufferedFunction(lib[margin.name()]), lib.compiled)


def run_compiled(model, integrator, t_eval, y0, x0, tol, max_iter, measure, threshold, progress=None):
    """Integrate the actuator-space free fall in compiled code; the singularity found stage by stage near it.

    Far from the threshold a compiled call takes whole steps and ``rcond(J_d)`` is checked at each
    accepted state; once it is below ``HANDOVER`` times the threshold, attempts run one at a
    time and every stage they evaluate is checked, in order, as the Python root tracker does: the
    run stops at the first stage below the threshold (a :class:`~srspm_ctrl.errors.SingularityError`
    with that stage's time and actuators). A stage whose Newton does not converge in the compiled
    steps hands the rest over to the Python tracker.

    Returns
    -------
    run : IntegrationResult
        Output samples reached (``failure`` set when the singularity stopped the run).
    poses : (N, n_task) ndarray
        The pose at each output sample.
    handover : tuple or None
        ``(t, h, y, x, remaining output times)`` for the Python tracker, or None.
    compiled : bool
    """
    m, n = model.n_actuators, model.n_task
    step, attempt, jacobian, margin, compiled = compiled_actuator_fall(
        model, (integrator.method, integrator.rtol, integrator.atol), float(tol), int(max_iter),
        selection_key(integrator.codegen))
    c = TABLEAUS[integrator.method][0]
    span = t_eval[-1] - t_eval[0]
    h0 = integrator.h_init or (span / max(len(t_eval) - 1, 1)) * 1e-2
    layout = fall_layout(model)
    z = layout.pack(t=t_eval[0], h=h0, steps=0.0, rejected=0.0, status=integrator.STATUS_OK, y=y0, accepted=0.0, x=x0)
    i_t, i_h, i_steps, i_rejected, i_status, i_accepted = (layout.index(k) for k in (
        "t", "h", "steps", "rejected", "status", "accepted"))
    y_part, x_part = layout.slice("y"), layout.slice("x")
    ts, ys, poses = [t_eval[0]], [np.array(y0, dtype=float)], [np.array(x0, dtype=float)]
    n_jd = model.system.m
    near = False

    def rcond(pose):
        return conditioning(jacobian(pose)[0].reshape(n_jd, n_jd, order="F"), measure)

    def result(failure=None):
        steps, rejected = int(z[i_steps]), int(z[i_rejected])
        return IntegrationResult(t=np.array(ts), y=np.array(ys), t_last=z[i_t], y_last=z[y_part].copy(),
                                 steps=steps, rejected=rejected, failure=failure, h_next=z[i_h],
                                 rhs_evaluations=(steps + rejected) * len(c))

    for k, t_out in enumerate(t_eval[1:], start=1):
        while z[i_t] < t_out:
            before = z.copy()
            z[i_accepted] = 0.0
            if not near:
                z = step(z, t_out)[0].copy()
            else:
                z_next, thetas, stage_x, h_try = (o.copy() for o in attempt(z, t_out))
                if z_next[i_status] == integrator.STATUS_OK:  # check each evaluated stage, in order
                    thetas, stage_x = thetas.reshape(m, -1, order="F"), stage_x.reshape(n, -1, order="F")
                    for i in range(len(c)):
                        if margin(stage_x[:, i])[0][0] != 1.0:
                            z = before
                            return result(), np.array(poses), (before[i_t], before[i_h], before[y_part].copy(),
                                                               before[x_part].copy(), t_eval[k:]), compiled
                        if measure != "none":
                            value = rcond(stage_x[:, i])
                            if value < threshold:
                                z = before
                                return result(SingularityError(
                                    f"gain-type singularity approached: {measure}(J_d) too small",
                                    time=float(before[i_t] + c[i] * h_try[0]), pose=thetas[:, i], measure=value,
                                    threshold=threshold)), np.array(poses), None, compiled
                z = z_next
            failed = z[i_status] != integrator.STATUS_OK or z[i_steps] + z[i_rejected] >= integrator.max_steps
            if not failed and z[i_accepted] == 1.0:
                x = z[x_part]
                failed = margin(x)[0][0] != 1.0
                if not failed and not near and measure != "none":
                    near = rcond(x) < HANDOVER * threshold
            if failed:  # the Python tracker takes this step again, stage by stage, and everything after
                z = before
                return result(), np.array(poses), (before[i_t], before[i_h], before[y_part].copy(),
                                                   before[x_part].copy(), t_eval[k:]), compiled
        ts.append(z[i_t])
        ys.append(z[y_part].copy())
        poses.append(z[x_part].copy())
        if progress is not None:
            progress(z[i_t])
    return result(), np.array(poses), None, compiled
