"""kernels.hand_markers: compiled points of the hand's segments against the numpy chains,
finite differences, and the per-frame solve's round trip."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from condyle import CondyleError, anatomy
from condyle.hand import Hand
from condyle.kernels import hand_markers, spatial
from condyle.kernels.lm_large import check_jacobian
from condyle.kernels.status import Status

AGREE = 1e-10  # mm: compiled against numpy, the same arithmetic
FD_TOL = 1e-5  # mm/rad: central differences of step FD_STEP
FD_STEP = 1e-6
SOLVE_TOL = 1e-6  # mm: a round trip of exact targets ...
START_OFF = 0.15  # rad: ... from a start this far off every angle (the solve is local)


def _digit(hand, d):
    if d == 0:
        return hand.thumb.record, True, [9, 8, 6, 3, 0], slice(0, 5)
    return hand.fingers[d - 1].geometry, False, [8, 7, 5, 3, 1, 0], slice(1 + 4 * d, 5 + 4 * d)


@pytest.mark.parametrize("d", range(5))
def test_points_match_numpy_and_finite_differences(hand, rng, d):
    record, thumb, frames, cols = _digit(hand, d)
    q = rng.uniform(-0.4, 0.9, (6, 21))[:, cols]
    off = rng.normal(0.0, 6.0, (len(frames), 3))
    p, origin, axes, J = hand_markers.digit_points(record, thumb, frames, off, q)
    numpy = spatial.thumb_points_and_jacobian if thumb else spatial.finger_points_and_jacobian
    p_np, J_np = numpy(record, q, list(zip(frames, off, strict=True)))
    np.testing.assert_allclose(p, p_np, atol=AGREE)
    np.testing.assert_allclose(J, J_np, atol=AGREE)
    # The frames' origins and axes hold the points: p = origin + axes @ offset.
    np.testing.assert_allclose(origin + np.einsum("nkij,kj->nki", axes, off), p, atol=AGREE)
    for c in range(q.shape[1]):
        dq = np.zeros(q.shape[1])
        dq[c] = FD_STEP
        up = hand_markers.digit_points(record, thumb, frames, off, q + dq)[0]
        down = hand_markers.digit_points(record, thumb, frames, off, q - dq)[0]
        np.testing.assert_allclose((up - down) / (2 * FD_STEP), J[..., c], atol=FD_TOL)


@pytest.mark.parametrize("d", [0, 2])
def test_check_jacobian_of_the_point_residuals(hand, rng, d):
    # The per-frame solve's point rows (p(q) - target) and their Jacobian, as one frame's
    # dense pair for the derivative check of both solvers.
    record, thumb, frames, cols = _digit(hand, d)
    off = rng.normal(0.0, 6.0, (len(frames), 3))
    q = rng.uniform(-0.4, 0.9, 21)[cols]
    target = rng.normal(0.0, 30.0, (len(frames), 3))

    def fun(x):
        return (hand_markers.digit_points(record, thumb, frames, off, x[None])[0][0]
                - target).ravel()

    def jac(x):
        return hand_markers.digit_points(record, thumb, frames, off, x[None])[3][0].reshape(
            -1, len(x))

    assert check_jacobian(fun, jac, q) < FD_TOL
    assert check_jacobian(fun, lambda x: jac(x) * 1.01, q) > 1e-3


@pytest.mark.parametrize("d", [1, 4])
def test_solve_round_trip_and_batch(hand, rng, d):
    record, thumb, frames, cols = _digit(hand, d)
    frames = [8, 5, 3]  # the tip, the intermediate and the proximal phalanx
    lim = hand.limits[cols]
    q = rng.uniform(lim[:, 0] * 0.5, lim[:, 1] * 0.5, (20, 4))
    # Skin markers: dorsal of the bone, along its segment.
    off = np.array([0.0, -7.0, 8.0]) + rng.normal(0.0, 1.0, (3, 3))
    targets = hand_markers.digit_points(record, thumb, frames, off, q)[0]
    seen = np.ones((20, 3), dtype=bool)
    seen[3, 2] = False  # one point unseen: the other two still pin the finger
    x, status, iters = hand_markers.solve_digit(
        record, thumb, frames, off, targets, seen, q, q + START_OFF, limits=lim,
        penalised=np.ones(4, bool), weights=(0.0, 0.0, 1e3))
    assert np.all(status != Status.MAX_ITER) and iters.max() < hand_markers.RULES[0]
    # The points reached (of several exact poses, the solve may find another).
    got = hand_markers.digit_points(record, thumb, frames, off, x)[0]
    np.testing.assert_allclose(got[seen], targets[seen], atol=SOLVE_TOL)
    one, _, _ = hand_markers.solve_digit(
        record, thumb, frames, off, targets[7:8], seen[7:8], q[7:8], q[7:8] + START_OFF,
        limits=lim, penalised=np.ones(4, bool), weights=(0.0, 0.0, 1e3))
    np.testing.assert_allclose(one[0], x[7], atol=1e-12)


def test_bounded_iterations_reported(hand):
    record, thumb, frames, cols = _digit(hand, 2)
    targets = np.full((1, 1, 3), 500.0)  # out of reach: ends at the bound or a minimum
    x, status, iters = hand_markers.solve_digit(
        record, thumb, frames[:1], np.zeros((1, 3)), targets, np.ones((1, 1), bool),
        np.zeros((1, 4)), np.zeros((1, 4)), limits=hand.limits[cols],
        penalised=np.ones(4, bool), weights=(1.0, 0.0, 1e3), rules=(3, *hand_markers.RULES[1:]))
    assert iters[0] <= 3 and np.isfinite(x).all()
    assert status[0] == Status.MAX_ITER


# The per-frame solve's results for a fixed problem (coupling, prior and limits all
# acting; one point unseen), recorded with the solve as it compiled before its point and
# residual were called rather than inlined: how the kernels compile must not move them.
REF_TOL = 1e-9  # rad
# The limits they were recorded with (the hand's contact-angle limits of then, degrees):
# fixed here, so that a change of the hand's default ranges does not move them.
REF_LIMITS_DEG = np.array([(-25.0, 45.0), (-15.0, 50.0), (-15.0, 15.0), (-10.0, 55.0),
                           (-20.0, 80.0)] + [(-20.0, 20.0), (-45.0, 90.0), (-5.0, 100.0),
                                             (-15.0, 90.0)] * 4)
REF_X = {
    0: [[-0.13981485491256065, -0.08601432925813436, -0.08235741898406894,
         -0.042859484453030325, -0.10687253798223031],
        [0.17037740674639623, 0.20738050379921458, 0.020120963209629292,
         0.2489816665004537, 0.3298672286269283],
        [0.46873181837016176, 0.4497858917589765, 0.014414452155544006,
         0.5814598378207929, 0.751930052742]],
    2: [[-0.07943021326865503, -0.23660675548263427, -0.02696046610667092,
         -0.07264408147328916],
        [0.09546584856141552, 0.6290639949692521, -0.06454424580891463,
         -0.04954567602409694],
        [0.18295175451867754, 1.4419028598036816, -0.3504630261204918,
         -0.6450838126540231]],
}


#: The contact-form coupling theta3 = 1.3 theta4 (unit circles: contact angle = bone angle).
CONTACT_1_3 = (1.3, 1.0, 1.0, 1.0, 1.0)


def test_solve_holds_the_anatomical_coupling(hand):
    """With a stiff coupling row and one tip target, a finger lands on phi3 = alpha phi4."""
    finger = hand.index
    record = finger.geometry
    lim = finger.limits
    q = hand.couple(np.tile(np.r_[np.zeros(5), 0.1, 0.6, 0.7, 0.0, np.zeros(12)], (4, 1)))
    q[:, 6] += np.linspace(-0.2, 0.2, 4)
    targets = hand_markers.digit_points(record, False, [8], np.zeros((1, 3)), q[:, 5:9])[0]
    rec = hand.coupling_records[0]
    x, done, _ = hand_markers.solve_digit(
        record, False, [8], np.zeros((1, 3)), targets, np.ones((4, 1), bool), q[:, 5:9] * 0.9,
        q[:, 5:9] * 0.9, coupling=rec, limits=lim, penalised=np.ones(4, bool),
        weights=(1e3, 0.0, 1e3))
    assert done.all()
    defect = anatomy.coupling_terms(rec[1:], rec[0], x[:, 2], x[:, 3])[0]
    np.testing.assert_allclose(defect, 0.0, atol=1e-9)
    np.testing.assert_allclose(x, q[:, 5:9], atol=1e-6)  # the states it was made from


# Local (not conftest's hand): the 185 mm by 82 mm hand REF_X was recorded on, before the
# thumb's conjunct pronation (its coupling 0: the two CMC axes alone).
@pytest.fixture(scope="module")
def reference_hand():
    hand = Hand.from_anthropometry(185.0, 82.0)
    return hand.replace(thumb=hand.thumb.replace(cmc_pronation_coupling=0.0))


@pytest.mark.parametrize("d", sorted(REF_X))
def test_solve_reference_values(reference_hand, d):
    record, thumb, _, cols = _digit(reference_hand, d)
    frames = [9, 6] if thumb else [8, 5]
    lim = np.radians(REF_LIMITS_DEG)[cols]
    m = lim.shape[0]
    q = np.linspace(lim[:, 0] * 0.3, lim[:, 1] * 0.6, 3)
    off = np.array([[1.0, -7.0, 9.0], [-0.5, -6.0, 12.0]])
    targets = hand_markers.digit_points(record, thumb, frames, off, q)[0] + [0.4, -0.3, 0.2]
    seen = np.ones((3, 2), dtype=bool)
    seen[1, 0] = False
    x, done, _ = hand_markers.solve_digit(
        record, thumb, frames, off, targets, seen, q * 0.9, np.zeros((3, m)), coupling=CONTACT_1_3,
        limits=lim * 0.5, penalised=np.ones(m, bool), weights=(5.0, 0.1, 50.0))
    assert done.all()
    np.testing.assert_allclose(x, REF_X[d], rtol=0, atol=REF_TOL)
    # Frame by frame, the same (each frame its own problem, its own damping).
    for n in range(3):
        one, _, _ = hand_markers.solve_digit(
            record, thumb, frames, off, targets[n:n + 1], seen[n:n + 1], q[n:n + 1] * 0.9,
            np.zeros((1, m)), coupling=CONTACT_1_3, limits=lim * 0.5, penalised=np.ones(m, bool),
            weights=(5.0, 0.1, 50.0))
        np.testing.assert_array_equal(one[0], x[n])


def test_the_digit_is_told_by_its_angles_count(hand):
    with pytest.raises(CondyleError, match=r"thumb's states to have shape \(n, 5\)"):
        hand_markers.digit_points(hand.thumb.record, True, [1], np.zeros((1, 3)),
                                  np.zeros((2, 4)))
    with pytest.raises(CondyleError, match=r"finger's states to have shape \(n, 4\)"):
        hand_markers.solve_digit(hand.fingers[0].geometry, False, [1], np.zeros((1, 3)),
                                 np.zeros((1, 1, 3)), np.ones((1, 1), bool), np.zeros((1, 5)),
                                 np.zeros((1, 5)), limits=np.zeros((5, 2)),
                                 penalised=np.ones(5, bool), weights=(1.0, 1.0, 1.0))


@pytest.mark.skipif(not hand_markers.backend.HAVE_NUMBA, reason="numba is not installed")
def test_read_only_inputs_compile_no_second_signature(hand, rng):
    # The hand's records (its couplings, its limits) are read-only, which numba types
    # apart: taken as they are, a first fit compiled the solve loop twice.
    record, thumb, frames, cols = _digit(hand, 2)
    q = rng.uniform(0.1, 0.5, (3, 4))
    off = rng.normal(0.0, 6.0, (len(frames), 3))

    def call(read_only):
        args = [np.array(frames), off.copy(), q.copy(), hand.limits[cols].copy(),
                np.ones(4, bool), np.array([1.0, 5.0, 8.0, 5.0, 8.0])]
        for a in args:
            a.setflags(write=not read_only)
        fr, o, x, lim, pen, cpl = args
        targets = hand_markers.digit_points(record, thumb, fr, o, x)[0]
        hand_markers.solve_digit(record, thumb, fr, o, targets, np.ones((3, len(fr)), bool),
                                 x, x, coupling=cpl, limits=lim, penalised=pen,
                                 weights=(1.0, 1.0, 1.0))
        return [list(loop.signatures) for loop in hand_markers._LOOPS]

    assert call(read_only=True) == call(read_only=False)


def test_compile_ahead_compiles_the_loops_beside(hand, monkeypatch):
    from condyle.kernels import ahead, backend

    loops = hand_markers._LOOPS
    monkeypatch.setattr(backend, "ready", lambda loop: False)  # as on an empty cache
    thread = hand_markers.compile_ahead(hand.fingers[0].geometry, hand.thumb.record)
    assert thread is not None and thread.name == "condyle-compile"
    assert set(ahead.waiting()) <= set(loops)  # the calls wait for the processes
    thread.join(timeout=600)
    assert not thread.is_alive() and not ahead.waiting()
    assert all(loop.signatures for loop in loops)  # compiled, or loaded from the cache
    monkeypatch.setattr(backend, "ready", lambda loop: bool(loop.overloads))
    assert hand_markers.compile_ahead(hand.fingers[0].geometry, hand.thumb.record) is None


def test_compile_ahead_without_its_process_compiles_here(hand, monkeypatch):
    from condyle.kernels import ahead, backend

    monkeypatch.setattr(backend, "ready", lambda loop: False)
    monkeypatch.setattr(hand_markers, "CHILD", "raise SystemExit(3)")
    thread = hand_markers.compile_ahead(hand.fingers[0].geometry, hand.thumb.record)
    thread.join(timeout=600)
    assert not ahead.waiting()  # no call is left waiting
    assert all(loop.signatures for loop in hand_markers._LOOPS)
    p = hand_markers.digit_points(hand.thumb.record, True, [1], np.zeros((1, 3)),
                                  np.zeros((1, 5)))[0]
    assert np.isfinite(p).all()


def test_a_call_waits_for_the_process_a_bounded_time(hand, monkeypatch):
    import threading

    from condyle.kernels import ahead

    monkeypatch.setattr(ahead, "AHEAD_TIMEOUT", 0.01)
    monkeypatch.setitem(ahead._PENDING, hand_markers._points_loop, threading.Event())
    p = hand_markers.digit_points(hand.thumb.record, True, [1], np.zeros((1, 3)),
                                  np.zeros((1, 5)))[0]  # never told: compiled (or loaded) here
    assert np.isfinite(p).all()


@pytest.mark.parametrize("loops", [("_points_loop",), ("_solve_loop",)])
def test_compile_here_compiles_the_loops_named(loops):
    # (what one process of compile_ahead runs: the names it says are those it was given)
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        hand_markers.compile_here(say=True, loops=loops)
    assert out.getvalue().split() == list(loops)


@pytest.mark.slow
@pytest.mark.skipif(not hand_markers.backend.HAVE_NUMBA, reason="numba is not installed")
def test_on_an_empty_cache_the_loops_compile_in_their_own_process(tmp_path):
    # The caller compiles neither loop (numba's compile events), says the notice once,
    # and gets the same points as the loops compiled here.
    code = """
        import json
        import numpy as np
        from numba.core import event
        from condyle.hand import Hand
        from condyle.kernels import hand_markers

        compiled = []

        class Listen(event.Listener):
            def on_start(self, ev):
                compiled.append(ev.data["dispatcher"].py_func.__name__)

            def on_end(self, ev):
                pass

        event.register("numba:compile", Listen())
        hand = Hand.from_anthropometry(185.0, 82.0)
        hand_markers.compile_ahead(hand.fingers[0].geometry, hand.thumb.record)
        p = hand_markers.digit_points(hand.thumb.record, True, [9, 3], np.ones((2, 3)),
                                      np.full((1, 5), 0.2))[0]
        print(json.dumps({"compiled": [n for n in compiled if n.endswith("_loop")],
                          "p": p.tolist()}))
    """
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "CONDYLE_COMPILE_NOTICE": "1",
           "PYTHONPATH": os.pathsep.join(sys.path)}
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env, text=True,
                         capture_output=True, timeout=900, check=True)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["compiled"] == []
    assert out.stderr.count("compiling its kernels once") == 1
    hand = Hand.from_anthropometry(185.0, 82.0)
    p = hand_markers.digit_points(hand.thumb.record, True, [9, 3], np.ones((2, 3)),
                                  np.full((1, 5), 0.2))[0]
    np.testing.assert_array_equal(got["p"], p)
