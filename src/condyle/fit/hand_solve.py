"""The hand fit's two solves, its residuals and its priors (:func:`condyle.fit.hand.fit_hand`).

* :func:`solve_shared`: the shared parameters (hand frame, scale, length factors,
  marker offsets) and the states of a subset of the frames, by Levenberg-Marquardt
  with each frame's block eliminated (the Schur complement, as in bundle
  adjustment): first joint steps, then variable projection (every frame's states
  solved afresh for each step of the shared parameters).
* :func:`solve_states`: every frame's state with the shared parameters fixed, each
  digit of each frame a small compiled problem of its own
  (:func:`condyle.kernels.hand_markers.solve_digit`).

Besides the markers, the residuals hold each finger's PIP-DIP coupling, a weak pull of
each state toward its start, the limits (one-sided), the offsets' pull toward their
start and their bounds on the skin, and the length factors' pull toward 1.
"""

from __future__ import annotations

import numpy as np

from ..anatomy import coupling_terms
from ..kernels.hand_markers import solve_digit
from ..kernels.lm_large import LargeRules, damp, solve_large
from ..kernels.status import Status
from .hand_model import digit_columns, digit_specs, moved, predict_markers, rotation

__all__ = ["COUPLING_WEIGHT", "LENGTH_PRIOR", "LIMIT_WEIGHT", "OFFSET_PRIOR", "SEED_GAIN",
           "SIZE_PRIOR", "SKIN_DEPTH_RANGE", "SKIN_LATERAL", "STATE_PRIOR", "STATIC_POSE_WEIGHT",
           "digit_costs", "prior_information", "solve_shared", "solve_states", "start_states",
           "state_information"]

_N_DOF = 21
#: Weight of each finger's coupling residual, mm/rad.
COUPLING_WEIGHT = 5.0
#: Weight of the offsets' pull toward their starting values (1/mm: a 10 mm move costs
#: as much as a 1 mm marker residual).
OFFSET_PRIOR = 1.0
#: How far a marker's offset may lie beyond either end of its segment, along it, mm,
#: and the weight of the one-sided penalty beyond (1/mm).
OFFSET_MARGIN = 5.0
OFFSET_BOUND_WEIGHT = 100.0
#: How far a skin marker's centre may lie dorsal of its bone's axis, mm: at least
#: about the dorsal half-depth of a finger segment (bone, tendon and skin: adult finger
#: segments are some 10-20 mm deep palmar to dorsal, Buchholz and Armstrong 1991,
#: Human Factors 33(4):429-441, who measured them), at most that plus a marker's base
#: and radius. Chosen from those magnitudes, not fitted: no marker inside a finger.
SKIN_DEPTH_RANGE = (3.0, 18.0)
#: How far a skin marker may lie to either side of its bone's dorsal midline, mm (about
#: a finger's half-breadth).
SKIN_LATERAL = 10.0
#: Weight of the joint limits' one-sided penalty, mm/rad: every movement's, abductions and
#: the thumb's included (their limits are the anatomical ranges). Stiff enough that a
#: pose ends at most a fraction of a degree beyond (a degree costs 8.7 mm), which the
#: fit then clips (:func:`condyle.fit.hand_anatomy.hold_limits`) and reports.
LIMIT_WEIGHT = 500.0
_PENALISED = np.ones(21, dtype=bool)
#: Weight of the digits' length corrections' pull toward 1 (mm per unit of log: a 5 %
#: correction costs as much as a 10 mm marker residual): the hand keeps the
#: anthropometric proportions unless the markers insist (the gauge of the scale).
LENGTH_PRIOR = 200.0
#: Weight of the hand's size's pull toward the starting hand's (mm per unit of log): a
#: Gaussian prior of the adult spread of hand length, about 5 % (one standard deviation:
#: about 10 mm of 190 for British men, 9 of 175 for women aged 19-65, in Pheasant and
#: Haslegrave 2006, Bodyspace, 3rd ed.), against a marker residual of about 2 mm: 2 / 0.05.
#: A long recording determines the size better than that; a short one does not, and
#: without it ran off to hands some 70 % longer than the start.
SIZE_PRIOR = 40.0
#: Weight of each frame's pull toward its starting state (mm/rad): it only keeps a
#: state that its markers do not determine (an unseen marker) where it started.
STATE_PRIOR = 0.1
#: Weight of a static trial's pull toward its known pose (mm/rad: 5 degrees off costs
#: about 1.7 mm, of the order of the markers' residuals), so that the pose, not the
#: offsets, is what the static frames fix.
STATIC_POSE_WEIGHT = 20.0
#: How much less (mm^2) a digit's solution from another seed must cost than the kept one
#: to replace it (:func:`start_states`): about one marker's noise variance (0.2 mm a
#: coordinate), so that a tie (an unseen digit, branches alike) keeps the first; a
#: digit on a far branch costs some 10 mm^2 more (the circular hand's thumb in the hand
#: recording).
SEED_GAIN = 0.1
#: Frames at most in the shared problem (evenly spread over the frames not held out).
MAX_SHARED_FRAMES = 1000
#: Iteration bound of the shared solve, and its damping's start (cautious: the first
#: Gauss-Newton steps from a guessed hand frame can leap to a far, poor minimum).
SHARED_MAX_ITER = 100
SHARED_LAMBDA0 = 10.0
#: Joint steps (shared parameters and states together) before the projected ones.
SHARED_JOINT_ITER = 30


def _coupling(rec, q):
    """Each finger's coupling rows ``w (phi3 - ratio phi4)`` ``(..., 4)`` and their
    derivatives by theta3 and theta4 (:func:`condyle.anatomy.coupling_terms`), of the
    couplings ``rec (4, 5)`` (:attr:`condyle.hand.tree.HandRecords.couplings`)."""
    cols = np.arange(4) * 4 + 5
    defect, d3, d4 = coupling_terms(rec[:, 1:], rec[:, 0], q[..., cols + 2], q[..., cols + 3])
    return COUPLING_WEIGHT * defect, COUPLING_WEIGHT * d3, COUPLING_WEIGHT * d4


# ---------------------------------------------------------------------- the solves
def _penalty_rows(rec, q, q_prior, state_weight=STATE_PRIOR):
    """Coupling, prior and limit rows ``(n, 46)`` and their Jacobian ``(n, 46, 21)``, of the
    hand's records ``rec`` (:class:`~condyle.hand.tree.HandRecords`).

    ``state_weight`` is one weight, or one per frame ``(n,)``."""
    n = q.shape[0]
    w = np.reshape(state_weight, (-1, 1)) if np.ndim(state_weight) else state_weight
    cols = np.arange(4) * 4 + 5
    r_c, J3, J4 = _coupling(rec.couplings, q)
    J_c = np.zeros((n, 4, _N_DOF))
    J_c[:, np.arange(4), cols + 2] = J3
    J_c[:, np.arange(4), cols + 3] = J4
    # The limits as a one-sided penalty: a pose past them (another branch of the same
    # markers, a finger bent backwards) costs LIMIT_WEIGHT mm per rad beyond.
    lim = rec.limits
    below, above = (q < lim[:, 0]) & _PENALISED, (q > lim[:, 1]) & _PENALISED
    r_l = LIMIT_WEIGHT * (np.where(below, q - lim[:, 0], 0.0)
                          + np.where(above, q - lim[:, 1], 0.0))
    J_l = LIMIT_WEIGHT * (below | above)[..., None] * np.eye(_N_DOF)
    r = np.concatenate([r_c, w * (q - q_prior), r_l], axis=1)
    J = np.concatenate([J_c, np.broadcast_to(np.reshape(w, (-1, 1, 1)) * np.eye(_N_DOF),
                                             (n, _N_DOF, _N_DOF)), J_l], axis=1)
    return r, J


def _offset_bounds(model):
    """Each offset's ``[lo, hi]`` per component, ``(n_m, 3)`` each, mm: across the finger
    within :data:`SKIN_LATERAL`, dorsal of the bone by :data:`SKIN_DEPTH_RANGE`, along
    the segment within it (:data:`OFFSET_MARGIN`)."""
    lo = np.empty((model.n_m, 3))
    hi = np.empty((model.n_m, 3))
    lo[:, 0], hi[:, 0] = -SKIN_LATERAL, SKIN_LATERAL
    lo[:, 1], hi[:, 1] = -SKIN_DEPTH_RANGE[1], -SKIN_DEPTH_RANGE[0]
    lo[:, 2], hi[:, 2] = -OFFSET_MARGIN, model.segment_lengths + OFFSET_MARGIN
    return lo, hi


def _prior(model, g, g0, weight=1.0):
    """The shared parameters' priors: residuals ``(p,)`` and Jacobian ``(p, n_shared)``,
    each times ``weight``.

    Each offset is pulled toward its start (:data:`OFFSET_PRIOR`) and held on its
    segment's dorsal skin (:func:`_offset_bounds`, a one-sided penalty): a marker slid
    beyond its bone or into the finger, the joints bent to match, is a far minimum the
    markers alone do not rule out.
    """
    k = 3 * model.n_m
    off = g[12:].reshape(-1, 3)
    lo, hi = _offset_bounds(model)
    below, above = off < lo, off > hi
    beyond = np.where(below, off - lo, 0.0) + np.where(above, off - hi, 0.0)
    # The size: g[6] is the log scale of the start's hand, model.size_offset the log of
    # the start's over the hand the fit was given (the prior's centre).
    size = SIZE_PRIOR * (g[6] + model.size_offset)
    r = np.concatenate([OFFSET_PRIOR * (g[12:] - g0[12:]), LENGTH_PRIOR * g[7:12],
                        OFFSET_BOUND_WEIGHT * beyond.ravel(), [size]])
    J = np.zeros((2 * k + 6, model.n_shared))
    J[np.arange(k), 12 + np.arange(k)] = OFFSET_PRIOR
    J[k + np.arange(5), 7 + np.arange(5)] = LENGTH_PRIOR
    J[k + 5 + np.arange(k), 12 + np.arange(k)] = OFFSET_BOUND_WEIGHT * (below | above).ravel()
    J[-1, 6] = SIZE_PRIOR
    return weight * r, weight * J


def _shared_system(model, g, g0, q, q_prior, obs, valid, state_weight=STATE_PRIOR,
                   prior_weight=1.0):
    """The shared solve's rows at ``(g, q)``, the markers' apart from the penalties'.

    Returns the marker rows ``r_m (n, 3 n_m)`` (zero where unseen), their Jacobians by
    the states ``(n, 3 n_m, 21)`` and by the shared parameters ``(n, 3 n_m, n_shared)``;
    the penalty rows ``(n, 46)`` and their Jacobian by the states ``(n, 46, 21)`` (they do
    not depend on the shared parameters: no block of zeros is built or multiplied); the
    priors' residuals ``(p,)`` and Jacobian ``(p, n_shared)``; and the cost.
    """
    n = q.shape[0]
    pred, Jq_m, Jg_m = predict_markers(model, g, q)
    mask = valid[..., None]
    r_m = np.where(mask, pred - np.nan_to_num(obs), 0.0).reshape(n, -1)
    Jq_m = (Jq_m * mask[..., None]).reshape(n, -1, _N_DOF)
    Jg_m = (Jg_m * mask[..., None]).reshape(n, -1, model.n_shared)
    r_p, J_p = _penalty_rows(model.records(g), q, q_prior, state_weight)
    rp, Jp = _prior(model, g, g0, prior_weight)
    cost = float(np.sum(r_m**2) + np.sum(r_p**2) + rp @ rp)
    return r_m, Jq_m, Jg_m, r_p, J_p, rp, Jp, cost


def _reduced(system):
    """The frames' blocks and the shared parameters' sums of :func:`_shared_system`'s rows.

    Returns ``Hqq = Jq^T Jq (n, 21, 21)``, ``Hgq = Jg^T Jq (n, n_shared, 21)``, ``Jq^T r
    (n, 21, 1)``, ``sum Jg^T Jg + Jp^T Jp (n_shared, n_shared)`` and ``sum Jg^T r + Jp^T rp
    (n_shared,)``; each product over the marker rows, the penalty rows' added by the states.
    """
    r_m, Jq_m, Jg_m, r_p, J_p, rp, Jp, _ = system
    JqT, JgT, JpT = (np.swapaxes(J, 1, 2) for J in (Jq_m, Jg_m, J_p))
    Hqq = JqT @ Jq_m + JpT @ J_p
    Hgq = JgT @ Jq_m
    Jqr = JqT @ r_m[..., None] + JpT @ r_p[..., None]
    # Per frame, then summed: one product over every frame's rows would be a large BLAS
    # call, which a threaded BLAS shares out (on a loaded machine at 100 times the CPU).
    Hgg = (JgT @ Jg_m).sum(axis=0) + Jp.T @ Jp
    Jgr = (JgT @ r_m[..., None])[..., 0].sum(axis=0) + Jp.T @ rp
    return Hqq, Hgq, Jqr, Hgg, Jgr


def solve_shared(model, g0, q0, obs, valid, g_start=None, q_start=None,
                 state_weight=STATE_PRIOR, max_iter=None, joint_iter=SHARED_JOINT_ITER,
                 prior_weight=1.0):
    """Shared parameters and the states of ``obs``'s frames, by variable projection.

    Every iteration solves each frame's states to convergence for the current shared
    parameters (:func:`solve_states`, each digit its own damping), then takes one
    Levenberg-Marquardt step in the shared parameters alone on the reduced problem (the
    frames' blocks eliminated: the Schur complement, Kaufman's projection). A joint
    step in everything, one damping for all frames, stalls: the thumb's Gauss-Newton
    model in a few frames fails and holds back every other frame's step. Done when an
    accepted step lowers the cost by less than :data:`SHARED_FTOL` of it (the loop, its
    damping and its stopping rules: :func:`condyle.kernels.lm_large.solve_large`).

    The first ``joint_iter`` steps are joint ones (a start from a guess: the states move
    with the shared parameters); a solve going on from a near point takes projected ones
    alone (there joint ones, one damping for every frame, were mostly rejected).
    ``prior_weight`` multiplies the shared parameters' priors' rows: ``sqrt(k / n)`` for
    ``k`` frames of a problem of ``n`` (:data:`condyle.fit.hand.START_FRAMES`), whose cost
    is then about ``k / n`` of the whole's, the priors' share the same (unscaled, they
    pull a subset's minimum away from the whole's). Returns the shared parameters, the
    states and ``(done, iterations, cost)``."""
    g = (g0 if g_start is None else g_start).copy()
    q = (q0 if q_start is None else q_start).copy()
    system = _shared_system(model, g, g0, q, q0, obs, valid, state_weight, prior_weight)
    ridge = LM_DIAG_FLOOR * np.eye(_N_DOF)
    steps = [0]

    def linearise(point, system):
        return _reduced(system), None

    def trial(point, system, reduced, lam):
        (g, q), (Hqq, Hgq, Jqr, Hgg, Jgr) = point, reduced
        steps[0] += 1
        joint = steps[0] <= joint_iter
        # Joint steps damp the frames' blocks too; projected ones solve them afresh.
        Hqq = damp(Hqq, lam, LM_DIAG_FLOOR) if joint else Hqq + ridge
        X = np.linalg.solve(Hqq, np.concatenate([np.swapaxes(Hgq, 1, 2), Jqr], axis=2))
        S = Hgg - (Hgq @ X[..., :-1]).sum(axis=0)
        grad = Jgr - (Hgq @ X[..., -1:])[..., 0].sum(axis=0)
        step = np.linalg.solve(damp(S, lam, LM_DIAG_FLOOR), -grad)
        g_new = moved(g, step)
        if joint:
            # (einsum: as one product, a matrix-vector product of every frame's rows would
            # go to a threaded BLAS, whose threads spin while the starts call it at once)
            q_new = q - X[..., -1] - np.einsum("njk,k->nj", X[..., :-1], step)
        else:
            q_new, _ = solve_states(model, g_new, q, obs, valid, q_prior=q0,
                                    state_weight=state_weight)
        sys_new = _shared_system(model, g_new, g0, q_new, q0, obs, valid, state_weight,
                                 prior_weight)
        return (g_new, q_new), sys_new[-1], sys_new, 0.0, None

    rules = LargeRules(SHARED_MAX_ITER if max_iter is None else max_iter, SHARED_FTOL,
                       lam0=SHARED_LAMBDA0, down=LM_DOWN, up=LM_UP, lam_min=LM_LAMBDA_MIN,
                       lam_max=LM_LAMBDA_MAX, diag_floor=LM_DIAG_FLOOR)
    res = solve_large(((g, q), system[-1], system), linearise, trial, rules)
    g, q = res.x
    return g, q, (res.done, res.iterations, res.cost)


def solve_states(model, g, q0, obs, valid, q_prior=None, state_weight=STATE_PRIOR):
    """Every frame's state with the shared parameters fixed: each digit of each frame its
    own small problem (a digit's markers see its angles only), solved by
    :func:`condyle.kernels.hand_markers.solve_digit` (compiled). (scipy's sparse ``trf``
    on the same problem, one block-diagonal system, took 44-49 times as long on 500 frames
    of the hand recording for the same rms: ``benchmarks/hand_fit.py``.)

    ``state_weight``: the pull toward ``q_prior`` (mm/rad), one or one per frame.
    Returns the states and ``(problems not converged, most iterations)``.
    """
    if np.ndim(state_weight):  # frames of each weight apart (the kernel takes one)
        q, stuck, most = q0.copy(), 0, 0
        prior = q0 if q_prior is None else q_prior
        for value in np.unique(state_weight):
            sel = np.asarray(state_weight) == value
            q[sel], (s, m) = solve_states(model, g, q0[sel], obs[sel], valid[sel],
                                          prior[sel], float(value))
            stuck, most = stuck + s, max(most, m)
        return q, (stuck, most)
    w, b, _, _, _ = model.unpack(g)
    rec, A = model.records(g), rotation(w)
    q = q0.copy()
    in_hand = (obs - b) @ A  # A^T (x - b), the markers in the hand frame
    stuck, most = 0, 0
    for d, idx, fr, off in digit_specs(model, g):
        cols = digit_columns(d)
        local = (in_hand[:, idx] - rec.origins[d]) @ rec.rotations[d]
        x, status, iters = solve_digit(
            rec.records[d], d == 0, fr, off, local, valid[:, idx],
            (q0 if q_prior is None else q_prior)[:, cols], q0[:, cols],
            coupling=None if d == 0 else rec.couplings[d - 1], limits=rec.limits[cols],
            penalised=_PENALISED[cols],
            weights=(COUPLING_WEIGHT, state_weight, LIMIT_WEIGHT),
            rules=(LM_MAX_ITER, *_RULES_REST), workers=None)
        q[:, cols] = x
        stuck += int(np.count_nonzero(status == Status.MAX_ITER))
        most = max(most, int(iters.max(initial=0)))
    return q, (stuck, most)


def digit_costs(model, g, q, obs, valid):
    """Each frame's cost per digit, ``(n, 5)``: its markers' squared residuals (mm^2)
    and its coupling's and limits' penalties (the states' weak prior left out)."""
    pred = predict_markers(model, g, q, jacobians=False)[0]
    r2 = np.where(valid, ((pred - np.nan_to_num(obs)) ** 2).sum(axis=-1), 0.0)
    r_p, _ = _penalty_rows(model.records(g), q, q, 0.0)
    p2 = r_p**2
    cost = np.zeros((q.shape[0], 5))
    np.add.at(cost.T, np.asarray(model.digits), r2.T)
    cost[:, 1:] += p2[:, :4]  # each finger's coupling
    lim = p2[:, 4 + _N_DOF:]
    for d in range(5):
        cost[:, d] += lim[:, digit_columns(d)].sum(axis=1)
    return cost


def start_states(model, g, seeds, obs, valid, q=None, q_costs=None, return_costs=False):
    """The frames' starting states: every frame's digits solved from each of ``seeds``
    (each ``(21,)`` rad) with the shared parameters ``g`` fixed, each digit of each frame
    keeping its least-cost solution. A global start for the shared solve, whose states
    otherwise all begin at one pose and can settle, digit by digit, on another branch of
    the same markers (a finger bent the other way with its markers slid along it).

    ``q`` ``(n, 21)``, optional: the frames' current states, each digit of each frame
    kept unless a seed's solution costs less (:func:`digit_costs`). A later solution
    replaces a kept one only where it costs :data:`SEED_GAIN` less: a digit whose
    markers are unseen costs nothing at any seed (its state is its start's), and one
    whose two branches fit its markers alike keeps the first. ``q_costs``: ``q``'s
    :func:`digit_costs`, if the caller has them. With ``return_costs``, the states and
    their costs ``(n, 5)``.
    """
    n = obs.shape[0]
    best_q, best_c = None, None
    if q is not None:
        best_q = q.copy()
        best_c = (digit_costs(model, g, q, obs, valid) if q_costs is None
                  else np.array(q_costs, dtype=float))
    for seed in np.atleast_2d(seeds):
        q, _ = solve_states(model, g, np.tile(seed, (n, 1)), obs, valid)
        c = digit_costs(model, g, q, obs, valid)
        if best_q is None:
            best_q, best_c = q, c
            continue
        for d in range(5):
            better = c[:, d] < best_c[:, d] - SEED_GAIN
            cols = digit_columns(d)
            best_q[better, cols] = q[better, cols]
            best_c[better, d] = c[better, d]
    return (best_q, best_c) if return_costs else best_q


#: The Levenberg-Marquardt rules of the two solves: the per-frame iteration bound; the
#: shared solve's relative cost decrease below which it is done, its damping factors and
#: bounds, the floor of Marquardt's scaling. A finger seen by two markers may crawl along
#: its poorly determined abduction: on the hand recording's 6000 frames 5 digit problems
#: took more than 500 iterations and converged within 3000 (same rms to 1e-9 mm); the
#: bound only costs where a problem needs it.
LM_MAX_ITER = 3000
#: A frame's digit is done when a step changes no angle by more than this (rad: a few
#: micrometres at a fingertip) or lowers its cost by less than this fraction.
STEP_TOL, COST_TOL = 1e-6, 1e-9
SHARED_FTOL = 1e-6
LM_DOWN, LM_UP = 3.0, 4.0
LM_LAMBDA_MIN, LM_LAMBDA_MAX = 1e-9, 1e9
LM_DIAG_FLOOR = 1e-9
#: The per-frame rules after the bound (condyle.kernels.lm's order): step (rad) and
#: relative cost decrease below which a frame is done, the damping's start and factors,
#: its bounds, the scaling's floor, the smallest cost the relative test divides by.
_RULES_REST = (STEP_TOL, COST_TOL, 1e-3, LM_DOWN, LM_UP, LM_LAMBDA_MIN, LM_LAMBDA_MAX,
               LM_DIAG_FLOOR, 1e-12)


def prior_information(model, g, g0):
    """``Jp^T Jp`` of the shared parameters' priors at ``g``."""
    Jp = _prior(model, g, g0)[1]
    return Jp.T @ Jp


def state_information(rec):
    """``J^T J`` of one frame's coupling and state-prior rows, ``(21, 21)``, of the hand's
    records ``rec`` (:class:`~condyle.hand.tree.HandRecords`)."""
    J = _penalty_rows(rec, np.zeros((1, _N_DOF)), np.zeros((1, _N_DOF)))[1][0]
    J = J[:4 + _N_DOF]  # not the limits' rows: zero within them
    return J.T @ J
