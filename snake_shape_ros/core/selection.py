"""Predictive mode selection (21)-(25), over every candidate mode of the phase at once.

At each switching time ``t_k`` the selector predicts ``q^(t, sigma)`` over ``[t_k, t_k + Delta T]``
for every candidate by integrating the joint input (9) (:class:`JointInput`, the same code the
controller runs) and the head error dynamics (13), and picks::

    min_sigma  J = a_scp V_scp(q^(t_{k+1})) + integral V(q^(tau)) dtau            (21), (24)
    s.t.       statically stable on [t_k, t_{k+1}]                                 (22)
               |phi_i(t)| <= phi_limit on [t_k, t_{k+1}]                          (23)

with ``V_scp = 1 / |phi^_{n'}(t_{k+1}) - phi_{n'}(t_k)|`` (25), the deadlock term.  With
``transition_support`` (not in the paper), (22) must also hold at ``t_k`` for the support of the
wheels grounded in both the present mode and the candidate: on a robot a lift or a lowering
takes a few tenths of a second, and while they move only those wheels surely carry the body
(pybullet, Fig. 5: a switch that left three front pairs grounded tipped the head 16 mm).  The
candidates are one batch: a step of the prediction is one call of the input law for all of
them.  When no candidate meets (22)-(23), the one with the smallest violation is taken and the
selection says so (``feasible`` is False).

A candidate must also have a feasible vertical posture at ``t_k``
(:mod:`~snake_shape_ros.core.posture`, robot ``lift_mechanism: pitch_at_axle``): pitch angles that
lift its pairs, with static torques within the servos' share and every grounded pair loaded.
That screen is exact, per candidate, never a table: a candidate without a feasible posture is
infeasible, and it is never selected, not even as the least-violating one (``posture_ok``).
With ``posture_horizon`` (not in the paper) the posture must also stay feasible at every
predicted state of the horizon: a grounded pair's load changes with the shape, and a posture
that fails within the period leaves the body on other wheels than the mode's (pybullet, Section
V pair 2: the head skidded 24 mm per sample until the next switching time).  The check runs on
the cheapest rows with a posture at ``t_k`` only, at most ``POSTURE_HORIZON_ROWS`` (16) of them, in the
order of their cost (J (24)); the first whose posture lasts the horizon is taken, else the one
whose posture lasts longest (the controller then replaces it when its posture fails,
:class:`~snake_shape_ros.core.controller.ShapeController`).
With ``slide_limit_m`` / ``slide_limit_rad`` (not in the paper) the same rows are also checked
for the head slide of their posture (:mod:`~snake_shape_ros.core.slide`, (S2)): a posture moves
the head on the floor without a joint turning, and the head feedback holds the head to its
reference plus that slide (``slide_compensation``), so the slide is head error while the mode is
in force (pybullet, Fig. 5 in real time: a mode whose posture turned the head 15 mrad left it
23 mrad off).  With ``hold_min`` (not in the paper) they are also checked for how firmly their
loaded pairs hold the body, at ``t_k`` and on the predicted path (:meth:`loaded_pairs_hold`): a
grounded pair holds its no-slip constraint only by friction, so the pairs with
``min_pair_load_n`` on them must hold the body by themselves
(:meth:`~snake_shape_ros.core.model.SnakeModel.hold_sigma`; pybullet, Section V pair 2: the
weight on three pairs of a nearly straight segment, the fourth at 0 N, and the head slid 15 mm
in 1.4 s).  The first of those rows that lasts the horizon, holds the body and slides within the
limits is taken; else a row that lasts, then one that holds, then one within the limits.  A
preference, not a screen: the last phase has one mode.
With ``transition_support`` the wheels grounded in both modes must carry the body (22) over the
whole move of the pitch joints from one posture to the next (the driver's profile,
:meth:`~snake_shape_ros.params.RobotParams.move_time_s`), not only at ``t_k``.

Two selectors solve it behind the same ``select`` contract (``selection`` parameter):

- :class:`ModeSelector` (``exhaustive``): the reference, every candidate over the full horizon
  (``S = round(Delta T / prediction_step_s)`` Euler steps).  The candidates grow as about
  ``2^(n - n')``: 99 in phase 1 for n = 8, 32,647 for n = 16 (``min_grounded_wheels`` 3, no
  ``max_lifted_run``).  A profile's table may be restricted: the ``experiment`` profile's
  ``max_lifted_run: 3`` drops every pattern with four adjacent lifted pairs (91 candidates in
  phase 1 for n = 8, 19,079 for n = 16), and "exhaustive" then means every candidate of that
  table.
- :class:`FastModeSelector` (``fast``): the same prediction, spent where it matters.

  0. *Small tables*: while ``candidates x max(S, max_coarse_steps) <= selection_budget`` it
     selects as the exhaustive one does, with the same work at every switching time.  With
     ``max_coarse_steps`` 5: in the ``simulation`` profile (budget 12000, S = 3) at most 2,400
     candidates, phase 1 up to n = 12 (1,981 candidates; 4,017 at n = 13); in the
     ``experiment`` profile (budget 6000, S = 7) at most 857, phase 1 up to n = 11 (716; 1,382
     at n = 12); later phases, with fewer candidates, up to larger n.
  1. *Exact screening at t_k*: (22) must already hold at ``t_k``, and the state at ``t_k`` is
     the same for every candidate, so the support margins of all lift patterns come from one
     sort of the contact points.  A candidate unstable now is infeasible; it is dropped.
  2. *Ranking prediction*: the survivors are predicted with ``steps = min(max_coarse_steps,
     selection_budget // survivors)`` Euler steps over ``Delta T``, each with the mean of k_eta
     (16) over the step (``selection_mean_gain``) or, as the full prediction, its value at the
     step's start (zero on the first step).  It is coarser than the full prediction only when
     ``steps < S``: in the ``experiment`` profile (S = 7) always; in the ``simulation`` profile
     (S = 3) never, so there, when the budget affords ``steps >= S``, every survivor gets the full
     prediction instead (the exhaustive selection over the candidates stable at ``t_k``).  When
     ``steps < min_coarse_steps`` (more survivors than the budget affords at 3 steps: at n = 16),
     a local search over lift patterns replaces the sweep, each pattern ranked by a
     ``min_coarse_steps``-step prediction (3 steps: as many as the ``simulation`` profile's full
     one, which with ``selection_mean_gain: false`` it then equals): from the best patterns found
     so far (a beam of ``keep``), every pattern one wheel away is predicted, until no new pattern
     enters the beam; then from the best patterns not yet expanded, until ``selection_budget //
     min_coarse_steps`` patterns are ranked, so that the work is the same at every switching time.
  3. *Full prediction* of the ``keep`` best by the ranking cost; the cheapest feasible one is
     taken.  When none of them is feasible, the next ``keep`` are predicted, twice at most;
     then the smallest violation among those predicted is taken, as the exhaustive one does.

  The prediction is the exhaustive one's code, so the fast selector picks the exhaustive
  mode whenever it lies among the fully predicted candidates.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from snake_shape_ros.core import stability
from snake_shape_ros.core.cam import cam_speed
from snake_shape_ros.core.input_step import GUARD_FLOOR_RAD, RESTING_RATE, guard_speeds
from snake_shape_ros.core.joint_input import null_space_gain
from snake_shape_ros.core.posture import PostureModel
from snake_shape_ros.core.slide import head_slide


@dataclass
class Selection:
    """Outcome of one mode selection.

    Attributes
    ----------
    index : int
        Chosen row of the candidate table.
    lifted : numpy.ndarray of bool, shape (n,)
        Its lift pattern.
    cost : numpy.ndarray, shape (N_modes,)
        J (24) of every candidate (``inf`` for an infeasible one, and for one that was not
        predicted over the full horizon).
    feasible : numpy.ndarray of bool, shape (N_modes,)
        Which candidates meet (22) and (23) over the horizon (False when not predicted).
    support_margin : numpy.ndarray, shape (N_modes,)
        Smallest predicted stability margin [m] (at ``t_k`` only for a candidate that was
        not predicted over the full horizon).
    wall_time_s : float
        Wall time of the selection [s].
    cpu_time_s : float
        CPU time of the selecting thread [s] (the wall time less what other processes took).
    predicted : numpy.ndarray of bool, shape (N_modes,)
        Which candidates were predicted over the full horizon (all, for the exhaustive one).
    work : int
        Evaluations of the input law (9) the selection made, candidates x states over every
        prediction it ran: its work, free of the machine's speed (``benchmark`` reports its
        spread beside the time's).
    posture_ok : bool
        The chosen mode has a feasible posture.  False only when no predicted candidate has
        one; the controller then keeps every wheel down.
    """

    index: int
    lifted: np.ndarray
    cost: np.ndarray
    feasible: np.ndarray
    support_margin: np.ndarray
    wall_time_s: float
    cpu_time_s: float = 0.0
    predicted: np.ndarray | None = None
    work: int = 0
    posture_ok: bool = True

    @property
    def any_feasible(self) -> bool:
        """True when at least one candidate met the constraints."""
        return bool(self.feasible.any())


@dataclass
class Prediction:
    """J (24) and the constraint figures of a batch of candidates over one horizon.

    Attributes
    ----------
    cost : numpy.ndarray, shape (M,)
        J (24).
    worst_margin : numpy.ndarray, shape (M,)
        Smallest stability margin (22) over the horizon [m].
    worst_limit : numpy.ndarray, shape (M,)
        Largest ``|phi_i|`` over the horizon [rad].
    phi_path : numpy.ndarray, shape (M, S, n), optional
        Predicted joint angles after each Euler step, ``t_k + h .. t_k + Delta T`` [rad]; kept
        only with ``posture_horizon``.
    """

    cost: np.ndarray
    worst_margin: np.ndarray
    worst_limit: np.ndarray
    phi_path: np.ndarray | None = None


class ModeSelector:
    """Solves (21)-(25) by predicting every candidate of the phase (the ``exhaustive`` selector).

    Parameters
    ----------
    model : SnakeModel
        Kinematics.
    gains : ShapeControlParams
        ``switching_period_s``, ``prediction_step_s``, ``k_eta``, ``a_scp``,
        ``stability_margin_m``, cam settings.
    robot : RobotParams
        ``track_m`` and ``phi_limit_rad``.
    """

    def __init__(self, model, gains, robot):
        self.model = model
        self.gains = gains
        self.phi_limit = robot.phi_limit_rad
        self.track = robot.track_m
        self.steps = max(1, round(gains.switching_period_s / gains.prediction_step_s))
        self.work = 0  # input-law evaluations since the present selection started
        self.robot = robot
        self.postures = PostureModel(robot)

    def posture_feasible(self, candidates, phi) -> np.ndarray:
        """Which candidates have a feasible posture at ``phi`` (:meth:`PostureModel.feasible`), (N,)."""
        return self.postures.feasible(candidates, phi)

    def move_fraction(self, candidates, phi, current_lifted) -> np.ndarray:
        """Share of ``Delta T`` that the pitch joints take from the present posture to each candidate's, (N,).

        The driver moves every pitch joint with the same profile; the longest move of the
        switch decides (:meth:`RobotParams.move_time_s`).  ``carrier_arm``: one lift.
        """
        period = self.gains.switching_period_s
        if self.robot.lift_mechanism == 'carrier_arm':
            return np.full(candidates.shape[0], min(1.0, self.robot.lift_time_s() / period))
        now = self.postures.posture(current_lifted, phi).pitch_rad
        # An infeasible posture (NaN) is never taken: its move counts as the whole period.
        moves = np.abs(self.postures.pitch_batch(candidates, phi) - now[None, :]).max(axis=1)
        times = np.array([self.robot.move_time_s(d) if np.isfinite(d) else period for d in moves])
        return np.minimum(1.0, times / period)

    def support_margins(self, centres, theta, lifted) -> np.ndarray:
        """Stability margin (22) [m] of a batch of states, shape (M,)."""
        return stability.support_margins(centres, theta, lifted, self.track)

    def screen(self, candidates, w, phi) -> np.ndarray:
        """Support margin (22) [m] of every candidate at ``t_k``, shape (N_modes,)."""
        w = np.asarray(w, dtype=float)
        theta = self.model.link_yaws(w, phi)
        centres = self.model.link_centres(w, phi)
        return stability.support_margins_shared(centres, theta, candidates, self.track)

    def transition_margins(self, candidates, w, phi, current_lifted) -> np.ndarray | None:
        """Margin (22) [m] at ``t_k`` of the wheels grounded in both modes, shape (N_modes,).

        None when ``transition_support`` is off or the present pattern is unknown.  A wheel
        lifted in the present mode or in the candidate does not count: during the switch it is
        on its way up, or not down yet.
        """
        if not self.gains.transition_support or current_lifted is None:
            return None
        during = np.logical_or(candidates, np.asarray(current_lifted, dtype=bool)[None, :])
        return self.screen(during, w, phi)

    def predict(
        self,
        joint_input,
        candidates,
        w,
        phi,
        w_d,
        cam,
        steps: int | None = None,
        mean_gain: bool = False,
        during=None,
    ) -> Prediction:
        """Predict J (24) and the constraints (22)-(23) of ``candidates`` over ``Delta T``.

        ``steps`` Euler steps of (9) and (13) (default ``Delta T / prediction_step_s``), the
        integral of V by the trapezoid rule; the other arguments are those of :meth:`select`.
        With ``mean_gain`` each step uses the mean of k_eta (16) over the step instead of its
        value at the step's start, so that a coarse prediction keeps the null-space motion's
        total (the start value is zero on the first step).  ``during`` is ``(pattern, share)``:
        the wheels that carry the body while the pitch joints move (M, n) and the share of
        ``Delta T`` the move takes (M,); (22) is tested on those up to the end of the move.
        """
        gains = self.gains
        steps = self.steps if steps is None else int(steps)
        h = gains.switching_period_s / steps
        count = candidates.shape[0]
        w_hat = np.tile(np.asarray(w, dtype=float), (count, 1))
        phi_hat = np.tile(np.asarray(phi, dtype=float), (count, 1))
        scp = joint_input.scp
        scp_start = float(phi[scp])
        progress = np.full(count, cam.progress)
        self.work += count * (steps + 1)

        integral = np.zeros(count)
        path = [] if gains.posture_horizon else None  # phi_path, for the horizon's posture check
        worst_margin = np.full(count, np.inf)
        worst_limit = np.abs(phi_hat).max(axis=-1)
        previous_value = None
        for step in range(steps + 1):
            tau = step * h
            if mean_gain and step < steps:
                k_eta = mean_null_space_gain(tau, tau + h, gains.switching_period_s, gains.k_eta)
            else:
                k_eta = null_space_gain(tau, gains.switching_period_s, gains.k_eta)
            # One reference per candidate: the cam waits with k_t, which differs by mode.
            scp_ref, scp_rate = cam.reference(progress)
            terms = joint_input(w_hat, phi_hat, candidates, w_d, scp_ref, scp_rate, k_eta)
            worst_margin = np.minimum(
                worst_margin, self.support_margins(terms.centres, terms.theta, candidates)
            )
            if during is not None:
                moving = during[1] * gains.switching_period_s >= tau - 1e-12
                if step > 0 and moving.any():
                    # The previous step's state to this one: the move ends within (tau - h, tau].
                    margin = self.support_margins(terms.centres, terms.theta, during[0])
                    worst_margin = np.where(moving, np.minimum(worst_margin, margin), worst_margin)
            worst_limit = np.maximum(worst_limit, np.abs(phi_hat).max(axis=-1))
            if previous_value is not None:
                integral += 0.5 * (previous_value + terms.value) * h
            previous_value = terms.value
            if step == steps:
                break
            u, head_rate, scale = self.guarded(terms, phi_hat, h)
            phi_hat = phi_hat + h * u
            if path is not None:
                path.append(phi_hat)
            w_hat = w_hat + h * head_rate
            progress = np.minimum(1.0, progress + scale * cam_speed(terms, gains) * h / cam.duration)

        rotation = np.abs(phi_hat[:, scp] - scp_start)
        cost = gains.a_scp / np.maximum(rotation, 1e-9) + integral
        return Prediction(cost, worst_margin, worst_limit, None if path is None else np.stack(path, axis=1))

    def guarded(self, terms, phi_hat, step_s: float):
        """Return the predicted input after the joint limit guard's common scale, and the scale.

        Returns ``(u, head_rate, scale)`` of the batch, (M, n), (M, 3), (M,): each state's input
        scaled by :func:`~snake_shape_ros.core.input_step.limit_guard_scale` over one prediction
        step ``step_s`` [s], so that no predicted joint passes its limit.  Without it a finished
        joint that the head feedback pushes onto its limit is predicted past it, every
        candidate fails (23), and the goal holds until DEADLOCK, while the controller would
        hold that joint and go on.  The prediction takes only the guard's last step (the
        controller first redirects the speed into the null space and out of the head
        feedback): a common scale keeps every constraint of (1) and the self-collision brake's
        inequality, and predicts at most the progress that the controller makes.
        """
        g = self.gains
        scale = np.ones(terms.u.shape[0])
        if g.limit_guard_rad_s2 <= 0.0:
            return terms.u, terms.head_rate, scale
        # |u| <= u_limit (30): a joint whose margin allows u_limit (guard_speeds) is never capped.
        reach = max(g.u_limit_rad_s**2 / (2.0 * g.limit_guard_rad_s2), 2.0 * step_s * g.u_limit_rad_s)
        if np.abs(phi_hat).max() < self.phi_limit - GUARD_FLOOR_RAD - reach:
            return terms.u, terms.head_rate, scale
        u = terms.u
        outward = (u * phi_hat > 0.0) & (np.abs(u) > RESTING_RATE)
        if not outward.any():
            return terms.u, terms.head_rate, scale
        allowed = guard_speeds(phi_hat, self.phi_limit, step_s, g.limit_guard_rad_s2)
        with np.errstate(divide='ignore', invalid='ignore'):
            ratio = np.where(outward, allowed / np.abs(u), np.inf)
        scale = np.minimum(1.0, ratio.min(axis=1))
        return u * scale[:, None], terms.head_rate * scale[:, None], scale

    def feasible(self, prediction: Prediction) -> np.ndarray:
        """(22) and (23) over the horizon, shape (M,)."""
        return (prediction.worst_margin >= self.gains.stability_margin_m) & (
            prediction.worst_limit <= self.phi_limit
        )

    def violation(self, prediction: Prediction) -> np.ndarray:
        """How far (22) and (23) are missed, [m] + [rad], shape (M,) (0 when feasible)."""
        violation = np.maximum(self.gains.stability_margin_m - prediction.worst_margin, 0.0)
        return violation + np.maximum(prediction.worst_limit - self.phi_limit, 0.0)

    def posture_lasts(self, lifted, phi_path) -> int:
        """How many predicted states of ``phi_path`` (S, n) [rad], from the first, have a feasible posture.

        ``lifted`` (n bools) is one candidate; the count stops at the first state without one
        (S when the posture lasts the whole horizon).
        """
        lifted = np.asarray(lifted, dtype=bool)[None]
        for step, phi in enumerate(phi_path):
            if not self.postures.feasible(lifted, phi)[0]:
                return step
        return len(phi_path)

    def _choose(self, candidates, rows, prediction: Prediction, margin_now, started, phi) -> Selection:
        # ``started`` is (perf_counter, thread_time) at the start of the selection.
        """Take the cheapest feasible of the predicted ``rows``, else the one that violates least.

        ``margin_now`` is every candidate's margin (22) at ``t_k``, the transition's included; a
        prediction's own first step is the same state, so the minimum changes nothing else.
        A row without a feasible posture at ``phi`` is infeasible and is never taken while a
        row with one is predicted.  The posture screen runs down the predicted-feasible rows in
        the order of their cost, in chunks of ``POSTURE_CHUNK``, and stops at the first chunk
        with a feasible posture: the cheapest such row is the choice, exactly as if every row
        were screened.  The rows after it are not screened; ``feasible`` and ``cost`` count them
        as their prediction says.  Only when no predicted-feasible row has a posture is every
        row screened, for the least-violating choice.
        """
        margin_now = np.asarray(margin_now, dtype=float)
        prediction = Prediction(
            prediction.cost,
            np.minimum(prediction.worst_margin, margin_now[rows]),
            prediction.worst_limit,
            prediction.phi_path,
        )
        predicted_ok = self.feasible(prediction)
        posture_ok = np.ones(rows.size, dtype=bool)
        screened = np.zeros(rows.size, dtype=bool)
        order = np.argsort(np.where(predicted_ok, prediction.cost, np.inf), kind='stable')
        order = order[predicted_ok[order]]
        best = -1
        for start in range(0, order.size, POSTURE_CHUNK):
            chunk = order[start : start + POSTURE_CHUNK]
            ok = self.posture_feasible(candidates[rows[chunk]], phi)
            posture_ok[chunk], screened[chunk] = ok, True
            if ok.any():
                best = int(chunk[np.argmax(ok)])
                break
        path = prediction.phi_path if self.gains.posture_horizon else None
        if best >= 0 and (path is not None or self._slide_limited() or self._hold_preferred()):
            best = self._refine(candidates, rows, order, posture_ok, screened, path, phi, best)
        if best < 0:
            rest = ~screened
            posture_ok[rest] = self.posture_feasible(candidates[rows[rest]], phi)
            violation = np.where(posture_ok, self.violation(prediction), np.inf)
            best = int(np.lexsort((prediction.cost, violation))[0])
        feasible = predicted_ok & posture_ok
        count = candidates.shape[0]
        cost = np.full(count, np.inf)
        cost[rows] = np.where(feasible, prediction.cost, np.inf)
        all_feasible = np.zeros(count, dtype=bool)
        all_feasible[rows] = feasible
        margin = np.array(margin_now, dtype=float)
        margin[rows] = prediction.worst_margin
        predicted = np.zeros(count, dtype=bool)
        predicted[rows] = True
        index = int(rows[best])
        return Selection(
            index=index,
            lifted=candidates[index].copy(),
            cost=cost,
            feasible=all_feasible,
            support_margin=margin,
            wall_time_s=time.perf_counter() - started[0],
            cpu_time_s=time.thread_time() - started[1],
            predicted=predicted,
            work=self.work,
            posture_ok=bool(posture_ok[best]),
        )

    def _slide_limited(self) -> bool:
        """Whether ``slide_limit_m`` or ``slide_limit_rad`` bounds the posture's head slide."""
        return self.robot.lift_mechanism == 'pitch_at_axle' and (
            self.gains.slide_limit_m > 0.0 or self.gains.slide_limit_rad > 0.0
        )

    def _hold_preferred(self) -> bool:
        """Whether ``hold_min`` ranks the posed rows by how their loaded pairs hold the body."""
        return self.robot.lift_mechanism == 'pitch_at_axle' and self.gains.hold_min > 0.0

    def loaded_pairs_hold(self, lifted, phi, phi_path=None) -> bool:
        """Whether the loaded pairs of the posture of ``lifted`` hold the body at ``phi`` and on ``phi_path``.

        :meth:`PostureModel.holds` with ``hold_min`` at ``phi`` (n,) and at every predicted state
        of ``phi_path`` (S, n) [rad] (None: at ``phi`` only): the load moves among the grounded
        pairs as the shape changes within the period.
        """
        states = [phi] if phi_path is None else [phi, *phi_path]
        return all(self.postures.holds(lifted, state, self.model, self.gains.hold_min) for state in states)

    def slide_within_limits(self, lifted, phi) -> bool:
        """Whether the posture of ``lifted`` (n bools) at ``phi`` slides the head within the limits.

        The slide is (S2) of :func:`~snake_shape_ros.core.slide.head_slide`, from the flat posture:
        the head's true pose differs from the one the head feedback holds it to by that much
        while the mode is in force (``slide_compensation``).  A limit of 0 does not bound.
        """
        d_x, d_y, turn = head_slide(self.postures, lifted, phi)
        limit_m, limit_rad = self.gains.slide_limit_m, self.gains.slide_limit_rad
        return (limit_m <= 0.0 or math.hypot(d_x, d_y) <= limit_m) and (
            limit_rad <= 0.0 or abs(turn) <= limit_rad
        )

    def _refine(self, candidates, rows, order, posture_ok, screened, phi_path, phi, best) -> int:
        """``posture_horizon``, the pair loads and the slide limits: the cheapest posed row that keeps all.

        ``order`` is the predicted-feasible rows by cost, ``best`` the first with a posture at
        ``t_k``.  Up to ``POSTURE_HORIZON_ROWS`` rows posed at ``t_k``, from ``best`` on, are
        checked: over the horizon ``phi_path`` (M, S, n) (:meth:`posture_lasts`; every row lasts
        without it), for how its loaded pairs hold the body (``hold_min``,
        :meth:`loaded_pairs_hold`; every row holds without) and for the head slide of its
        posture (:meth:`slide_within_limits`; every row keeps it without limits).  The first
        row that keeps all three is returned; else the one first by (lasts the whole horizon,
        holds the body, slide within the limits, states its posture lasts), the cheapest of
        equals: a posture that fails within the period, or pairs that hold the body loosely,
        let it run on other wheels than the mode's or slide, a worse error than a posture's
        slide.  The rows screened at ``t_k`` on the way are marked in ``screened``
        and ``posture_ok``; the rows cheaper than the choice lose ``posture_ok``, so that the
        choice is the cheapest feasible row, as without the checks.
        """
        tail = order[int(np.flatnonzero(order == best)[0]) :]
        posed = []
        for start in range(0, tail.size, POSTURE_CHUNK):
            chunk = tail[start : start + POSTURE_CHUNK]
            todo = chunk[~screened[chunk]]
            if todo.size:
                posture_ok[todo] = self.posture_feasible(candidates[rows[todo]], phi)
                screened[todo] = True
            posed.extend(chunk[posture_ok[chunk]].tolist())
            if len(posed) >= POSTURE_HORIZON_ROWS:
                break
        limited, holding = self._slide_limited(), self._hold_preferred()
        steps = phi_path.shape[1] if phi_path is not None else 0
        top, choice = None, best
        for row in posed[:POSTURE_HORIZON_ROWS]:
            lifted = candidates[rows[row]]
            path = phi_path[row] if phi_path is not None else None
            lasts = self.posture_lasts(lifted, path) if path is not None else 0
            holds = not holding or self.loaded_pairs_hold(lifted, phi, path)
            slide_ok = not limited or self.slide_within_limits(lifted, phi)
            key = (lasts == steps, holds, slide_ok, lasts)
            if top is None or key > top:
                top, choice = key, row
            if key[:3] == (True, True, True):
                break
        cheaper = tail[: int(np.flatnonzero(tail == choice)[0])]
        posture_ok[cheaper] = False
        return choice

    def select(self, joint_input, candidates, w, phi, w_d, cam, current_lifted=None) -> Selection:
        """Choose the mode for the next switching period.

        Parameters
        ----------
        joint_input : JointInput
            The input law of the present phase.
        candidates : numpy.ndarray of bool, shape (N_modes, n)
            Lift patterns of the phase.
        w, phi : numpy.ndarray
            Measured state at ``t_k``: (3,) [m, m, rad] and (n,) [rad].
        w_d : numpy.ndarray, shape (3,)
            Desired head pose.
        cam : CamCurve
            The SCP reference; its progress is copied, not changed.
        current_lifted : numpy.ndarray of bool, shape (n,), optional
            The lift pattern in force at ``t_k``, for ``transition_support``.
        """
        started = time.perf_counter(), time.thread_time()
        self.work = 0
        moving = self.moving_support(candidates, phi, current_lifted)
        prediction = self.predict(joint_input, candidates, w, phi, w_d, cam, during=moving)
        rows = np.arange(candidates.shape[0])
        margin_now = prediction.worst_margin
        during = self.transition_margins(candidates, w, phi, current_lifted)
        if during is not None:
            margin_now = np.minimum(margin_now, during)
        return self._choose(candidates, rows, prediction, margin_now, started, phi)

    def moving_support(self, candidates, phi, current_lifted):
        """``(pattern, share)`` of :meth:`predict` for a switch from ``current_lifted``, or None.

        None when ``transition_support`` is off or the present pattern is unknown.
        """
        if not self.gains.transition_support or current_lifted is None:
            return None
        current = np.asarray(current_lifted, dtype=bool)
        during = np.logical_or(candidates, current[None, :])
        return during, self.move_fraction(candidates, phi, current)


class FastModeSelector(ModeSelector):
    """Solves (21)-(25) by screening, a ranking prediction and full prediction of the best (``fast``).

    See the module docstring for the stages and what each costs.  Parameters as
    :class:`ModeSelector`, and

    Parameters
    ----------
    keep : int
        Candidates predicted over the full horizon per round (and the local search's beam).
    coarse_budget : int
        ``selection_budget``: candidates x Euler steps of the ranking stage.  A table with
        ``candidates x max(S, max_coarse_steps)`` within it is selected exhaustively; more
        survivors than ``coarse_budget // min_coarse_steps`` switch the ranking to the local
        search, which ranks that many patterns.
    min_coarse_steps, max_coarse_steps : int
        Bounds of the ranking prediction's Euler steps over ``Delta T`` (the local search
        takes ``min_coarse_steps``).
    mean_gain : bool
        The ranking prediction takes each step's mean k_eta (16).
    """

    def __init__(
        self,
        model,
        gains,
        robot,
        keep: int = 16,
        coarse_budget: int = 6000,
        min_coarse_steps: int = 3,
        max_coarse_steps: int = 5,
        mean_gain: bool = True,
    ):
        super().__init__(model, gains, robot)
        self.mean_gain = mean_gain
        self.keep = int(keep)
        self.coarse_budget = int(coarse_budget)
        self.min_coarse_steps = int(min_coarse_steps)
        self.max_coarse_steps = int(max_coarse_steps)
        self._codes_of = {}  # id(candidates) -> (candidates, codes, order, sorted codes)

    def select(self, joint_input, candidates, w, phi, w_d, cam, current_lifted=None) -> Selection:
        """Choose the mode for the next switching period (arguments as :meth:`ModeSelector.select`)."""
        if candidates.shape[0] * max(self.steps, self.max_coarse_steps) <= self.coarse_budget:
            # Every candidate fits the budget over the full horizon: the exhaustive selection
            # itself, the same work at every switching time (module docstring).
            return super().select(joint_input, candidates, w, phi, w_d, cam, current_lifted)
        started = time.perf_counter(), time.thread_time()
        self.work = 0
        margin_now = self.screen(candidates, w, phi)
        during = self.transition_margins(candidates, w, phi, current_lifted)
        if during is not None:
            margin_now = np.minimum(margin_now, during)
        survivors = np.flatnonzero(margin_now >= self.gains.stability_margin_m)
        if survivors.size == 0:
            # Nothing is stable now: the least unstable, predicted, for the smallest violation.
            order = np.argsort(-margin_now, kind='stable')[: 4 * self.keep]
            ok = self.posture_feasible(candidates[order], phi)
            rows = np.concatenate([order[ok], order[~ok]])[: self.keep]
            prediction = self.predict(joint_input, candidates[rows], w, phi, w_d, cam)
            return self._choose(candidates, rows, prediction, margin_now, started, phi)

        # As many ranking steps as the budget affords for every survivor, within bounds.
        steps = min(self.max_coarse_steps, self.coarse_budget // survivors.size)
        if survivors.size > self.keep and steps >= self.steps:
            # A ranking as fine as the full prediction would cost as much: every survivor gets
            # the full prediction, which is the exhaustive selection over the candidates stable
            # at t_k (the others are infeasible).
            prediction = self.predict(joint_input, candidates[survivors], w, phi, w_d, cam)
            return self._choose(candidates, survivors, prediction, margin_now, started, phi)

        def coarse(rows, steps):
            return self.predict(joint_input, candidates[rows], w, phi, w_d, cam, steps, self.mean_gain)

        if survivors.size <= self.keep:
            ranked = self._first_posed(candidates, survivors, phi)
        elif steps >= self.min_coarse_steps:
            rough = coarse(survivors, steps)
            ranked = survivors[np.lexsort((rough.cost, self.violation(rough) > 0.0))]
            ranked = self._first_posed(candidates, ranked, phi)
        else:
            ranked = self._local_search(
                candidates, survivors, lambda rows: coarse(rows, self.min_coarse_steps), phi
            )

        if ranked.size == 0:
            # No survivor has a feasible posture: predicted for the record, none is taken.
            rows = survivors[: self.keep]
            prediction = self.predict(joint_input, candidates[rows], w, phi, w_d, cam)
            return self._choose(candidates, rows, prediction, margin_now, started, phi)
        rows = np.empty(0, dtype=np.int64)
        prediction = None
        for start in range(0, min(ranked.size, 3 * self.keep), self.keep):
            batch = ranked[start : start + self.keep]
            moving = self.moving_support(candidates[batch], phi, current_lifted)
            more = self.predict(joint_input, candidates[batch], w, phi, w_d, cam, during=moving)
            rows = np.concatenate([rows, batch])
            prediction = more if prediction is None else _join(prediction, more)
            if self.feasible(more).any():
                break
        return self._choose(candidates, rows, prediction, margin_now, started, phi)

    def _first_posed(self, candidates, ranked, phi) -> np.ndarray:
        """Return the rows of ``ranked`` with a feasible posture, in order, as far as needed.

        The posture screen runs down the ranking in chunks until the ``3 keep`` rows that the
        full prediction may take are found (or the ranking ends): exact for every row that is
        predicted, and no dearer than the rows it reaches.
        """
        wanted = 3 * self.keep
        kept = []
        found = 0
        for start in range(0, ranked.size, 2 * wanted):
            chunk = ranked[start : start + 2 * wanted]
            chunk = chunk[self.posture_feasible(candidates[chunk], phi)]
            kept.append(chunk)
            found += chunk.size
            if found >= wanted:
                break
        return np.concatenate(kept) if kept else ranked[:0]

    def _local_search(self, candidates, survivors, coarse, phi=None) -> np.ndarray:
        """Survivors ranked by the coarse cost, found by a beam search over one-wheel changes.

        The search spends its whole budget: when the beam settles (or has no new neighbour)
        before the budget is spent, it goes on from the best ``keep`` patterns whose
        neighbours it has not predicted yet.  So a selection's work does not depend on how
        soon the beam settles, and its time varies only with the machine (n = 16, 100 trials:
        the work varied 1.7x between selections when the search stopped at a settled beam).
        The bookkeeping is arrays over the table (:meth:`_pattern_codes`): a dict of the
        survivors' patterns, rebuilt at every selection, took 12 ms of an 81 ms selection at
        n = 16 (profiled) and made 32,647 Python objects each time.
        """
        count = candidates.shape[0]
        codes, order, sorted_codes = self._pattern_codes(candidates)
        flips = np.left_shift(np.int64(1), np.arange(candidates.shape[1], dtype=np.int64))
        survivor = np.zeros(count, dtype=bool)
        survivor[survivors] = True
        scored_rows = []  # in the order they were scored: the ranking's tie order
        rank_keys = []
        is_scored = np.zeros(count, dtype=bool)
        spent = [0]  # coarse predictions made: the budget counts these

        def score(rows):
            rows = np.asarray(rows, dtype=np.int64)
            _, first = np.unique(rows, return_index=True)
            rows = rows[np.sort(first)]  # each once, in the order given
            rows = rows[~is_scored[rows]]
            if rows.size:
                rough = coarse(rows)
                # Coarse-infeasible ones rank after every coarse-feasible one.
                rank_keys.extend(np.where(self.violation(rough) > 0.0, 1e300, 0.0) + rough.cost)
                scored_rows.extend(rows.tolist())
                is_scored[rows] = True
                spent[0] += rows.size

        def ranking():
            return np.asarray(scored_rows, dtype=np.int64)[np.argsort(rank_keys, kind='stable')]

        # Seeds: the survivors with the fewest and with the most lifted wheels.
        lifted_count = candidates[survivors].sum(axis=1)
        seeds = np.concatenate(
            [
                survivors[np.argsort(lifted_count, kind='stable')[: self.keep]],
                survivors[np.argsort(-lifted_count, kind='stable')[: self.keep]],
            ]
        )
        score(seeds)
        beam = ranking()[: self.keep]
        budget = min(self.coarse_budget // self.min_coarse_steps, survivors.size)
        expanded = np.zeros(count, dtype=bool)
        settled = False
        while spent[0] < budget:
            if settled:
                # The beam has settled: go on from the best patterns not expanded yet.
                ranked = ranking()
                beam = ranked[~expanded[ranked]][: self.keep]
                if not beam.size:
                    break
            expanded[beam] = True
            # Every pattern one wheel away from each beam member, member by member, wheel by wheel.
            wanted = (codes[beam][:, None] ^ flips[None, :]).ravel()
            place = np.minimum(np.searchsorted(sorted_codes, wanted), count - 1)
            rows = order[place[sorted_codes[place] == wanted]]
            neighbours = rows[survivor[rows] & ~is_scored[rows]]
            score(neighbours[: budget - spent[0]])
            new_beam = ranking()[: self.keep]
            settled = settled or not neighbours.size or np.array_equal(new_beam, beam)
            beam = new_beam
        # The posture screen (exact) runs down the ranking only as far as the full prediction
        # may reach: screening every pattern the search met took a third of an n = 16 selection.
        return self._first_posed(candidates, ranking(), phi) if phi is not None else ranking()

    def _pattern_codes(self, candidates):
        """Each lift pattern of ``candidates`` as an integer (bit i: wheel i + 1), and a sorted copy.

        Returns ``(codes, order, sorted_codes)``: ``codes[order]`` is ``sorted_codes``, so a
        pattern's row is ``order[searchsorted(sorted_codes, code)]``.  Kept per table: a phase's
        candidates do not change.
        """
        cached = self._codes_of.get(id(candidates))
        if cached is not None and cached[0] is candidates:
            return cached[1:]
        codes = candidates.astype(np.int64) @ np.left_shift(np.int64(1), np.arange(candidates.shape[1]))
        order = np.argsort(codes, kind='stable')
        sorted_codes = codes[order]
        # The table itself is held too, so that its id cannot be reused by another array.
        self._codes_of[id(candidates)] = (candidates, codes, order, sorted_codes)
        return codes, order, sorted_codes


POSTURE_CHUNK = 8  # rows per posture screen in _choose (the cheapest first)
POSTURE_HORIZON_ROWS = 16  # rows posed at t_k that posture_horizon checks over the horizon


def make_selector(model, gains, robot) -> ModeSelector:
    """Build the selector that ``gains.selection`` names (``exhaustive`` or ``fast``)."""
    if gains.selection == 'exhaustive':
        return ModeSelector(model, gains, robot)
    return FastModeSelector(
        model,
        gains,
        robot,
        keep=gains.selection_keep,
        coarse_budget=gains.selection_budget,
        mean_gain=gains.selection_mean_gain,
    )


def mean_null_space_gain(start: float, end: float, period: float, k_eta_max: float) -> float:
    """Mean of k_eta (16) over ``[start, end]`` [s] of the period."""
    omega = 2.0 * np.pi / period
    return k_eta_max * (1.0 - (np.sin(omega * end) - np.sin(omega * start)) / (omega * (end - start)))


def _join(a: Prediction, b: Prediction) -> Prediction:
    """Two predictions of disjoint candidate batches, one after the other."""
    return Prediction(
        np.concatenate([a.cost, b.cost]),
        np.concatenate([a.worst_margin, b.worst_margin]),
        np.concatenate([a.worst_limit, b.worst_limit]),
        None if a.phi_path is None or b.phi_path is None else np.concatenate([a.phi_path, b.phi_path]),
    )
