"""The paper's experiments as the report runs them, beside its published numbers.

Each ``run_*`` function takes a :class:`~condyle.report.results.Context`,
calls condyle's public API (the experiment modules do the work; this module
only arranges their results for the report), saves its figures and returns a
:class:`~condyle.report.results.Result`; the IK experiments (Figs. 7-8) are run by the
runner (:func:`condyle.report.runner.run_ik_heart`, ``run_ik_circle``), and
:func:`ik_section` writes what they give. These are the simulations; the
experiments on recordings are in :mod:`condyle.report.recordings`, the hand in
:mod:`condyle.report.hand`, sections beside this one, which
:data:`condyle.report.runner.EXPERIMENTS` lists in the paper's order. The
published numbers come from the one table of them,
:data:`condyle.experiments.published.PUBLISHED`.
"""

from __future__ import annotations

import numpy as np

from ..experiments.published import PAPER_TITLE, PUBLISHED
from ..finger import Finger
from ..workspace import sample_workspace
from .results import Result, Row

__all__ = ["PAPER_TITLE", "PUBLISHED", "ik_section", "run_animation", "run_model",
           "run_workspace"]

#: Seed of every random draw in the report, so that two runs agree.
SEED = 20200
#: The paper's workspace size.
WORKSPACE_SAMPLES = 8000
#: Frames and resolution of the report's animation (small: the HTML embeds it).
ANIMATION_FRAMES = 60
ANIMATION_DPI = 64
#: Clouds drawn to show how much the point-cloud IK's error depends on the draw.
PCL_SEEDS = 10
#: The pose drawn in the finger figure, degrees (coupled: 21 = 7 * 3).
FINGER_POSE_DEG = (10.0, 20.0, 21.0, 3.0)
#: The check values of the conventions: the paper finger, degrees in, mm out.
FK_CHECKS = (
    ((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 89.0)),
    ((10.0, -10.0, 20.0, 30.0), (14.3356234016, 12.3530405355, 81.3013603704)),
)


def _fmt3(v):
    return "(" + ", ".join(f"{x:.1f}" for x in v) + ")"


# ---------------------------------------------------------------------- the model (Figs. 2-4)
def run_model(ctx):
    """The elliptic joint and the finger drawn, elliptic beside circular; FK checks."""
    # lazy: plot: 10 more modules, loaded only when this runs
    from ..plot import plot_finger, plot_joint_comparison

    paper = Finger.paper()
    errors = [float(np.max(np.abs(paper.fk(t, degrees=True) - np.array(x))))
              for t, x in FK_CHECKS]
    elliptic = Finger.paper_elliptic()
    pose = np.radians(FINGER_POSE_DEG)
    tip_e, tip_c = elliptic.fk(pose), elliptic.circular().fk(pose)
    shift = float(np.linalg.norm(tip_e - tip_c))
    figures = (
        ctx.save(plot_joint_comparison(), "joint_elliptic_vs_circular.png",
                 "One joint, elliptic against circular (Fig. 3): (a) the frame angle \u03c6 "
                 "against the joint angle \u03b8 for axis ratios across/along from 0.5 to 2; "
                 "(b) the contact point's path on each ellipse with the bone's direction; "
                 "(c) a bone on an ellipse and on a circle at the same \u03b8."),
        ctx.save(plot_finger(elliptic, pose, title="the paper's elliptic finger at \u03b8 = "
                             + _fmt3(FINGER_POSE_DEG) + " degrees, beside the same bones on "
                             "circular joints"),
                 "finger_elliptic_vs_circular.png",
                 "The finger in 3-D with its bones and each joint's ellipse (Figs. 2 and 4), "
                 "the paper's elliptic parameter set beside the same bones on circular joints, "
                 "and both in the flexion plane (bottom)."),
    )
    paragraph = (
        "The joint turns its distal frame by \u03c6, the direction of the ellipse's normal, "
        "while the contact point moves along the ellipse; \u03c6 equals \u03b8 only on a circle "
        "(panel a). Where the ellipse is long along the bone (across/along < 1, the paper's "
        "flexion joints) the bone turns faster than \u03b8, so the same joint angles flex the "
        f"elliptic finger more: at \u03b8 = {_fmt3(FINGER_POSE_DEG)} degrees its fingertip is "
        f"{shift:.1f} mm from the circular finger's ({_fmt3(tip_e)} against {_fmt3(tip_c)} mm). "
        "The forward kinematics reproduces the check values of the conventions to "
        f"{max(errors):.1e} mm."
    )
    return Result(paragraph, figures=figures,
                  numbers={"fk_check_max_error_mm": max(errors), "tip_shift_mm": shift,
                           "tip_elliptic_mm": tip_e, "tip_circular_mm": tip_c})


# ---------------------------------------------------------------------- workspace (Fig. 6)
def run_workspace(ctx):
    """The paper's 8000-sample workspace, circular (its simulation) and elliptic."""
    from ..plot import plot_workspace  # lazy: plot: 10 more modules, loaded only when this runs

    circular = sample_workspace(Finger.paper(), WORKSPACE_SAMPLES, seed=SEED)
    elliptic = sample_workspace(Finger.paper_elliptic(), WORKSPACE_SAMPLES, seed=SEED)
    # The elliptic cloud first, in the elliptic colour; the two drawn interleaved, so
    # that the larger circular cloud does not hide it.
    fig = plot_workspace(elliptic, compare=circular,
                         labels=("paper's elliptic set",
                                 "paper's simulation finger (circular joints)"))
    figure = ctx.save(fig, "workspace.png",
                      "The fingertip workspace (Fig. 6): 8000 random poses within the joint "
                      "limits, (a) the cloud in 3-D and (b)-(d) each tip coordinate against "
                      "each joint angle; the elliptic set's cloud (blue) and the simulation "
                      "finger's (orange), from the same angles, drawn interleaved so that "
                      "neither hides the other.")
    bc, be = circular.bounds, elliptic.bounds

    def extent(b):
        return ", ".join(f"{c} {lo:.0f} to {hi:.0f}" for c, lo, hi in zip("xyz", *b, strict=True))

    paragraph = (
        f"{WORKSPACE_SAMPLES} poses drawn uniformly within the paper's limits (theta1 in "
        "[-50, 50] degrees, the others in [0, 90]; the paper: "
        f"{PUBLISHED['workspace_samples']}). The simulation finger's tip spans {extent(bc)} mm; "
        f"the elliptic set's, from the very same angles, {extent(be)} mm: its MCP and PIP "
        "ellipses turn the bones further, so its cloud curls closer to the palm. Tip x "
        "depends on theta1 almost alone, y and z on the flexion angles, as in the paper's "
        "panels (b)-(d)."
    )
    ctx.cache["workspace"] = circular
    return Result(paragraph, figures=(figure,),
                  numbers={"samples": WORKSPACE_SAMPLES, "bounds_circular_mm": bc,
                           "bounds_elliptic_mm": be})


# ---------------------------------------------------------------------- IK (Figs. 7-8)
def _reached(res):
    """Which targets a solve reached: None (not known) for a plain look-up."""
    if res.method == "pcl" and res.reachable is None:
        return None
    return np.asarray(res.residual <= res.tol)


def solve_trajectory(finger, name, method="newton"):
    """One of the paper's trajectories and its IK, for the animation.

    Returns
    -------
    targets : ndarray, shape (n, 3)
        The path, mm.
    theta : ndarray, shape (n, 4)
        The solved angles, rad.
    reached : ndarray of bool, shape (n,)
        Targets solved within the joint limits (all True for a look-up,
        which does not know).
    """
    # lazy: ik, trajectories load numba's compiled kernels, only when this runs
    from .. import trajectories
    from ..ik.methods import solve_finger

    targets = trajectories.trajectory(name)
    options = {"seed": SEED} if method == "pcl" else {}
    res = solve_finger(finger, targets, method, **options)
    reached = np.asarray(res.converged) if method == "newton" else _reached(res)
    if reached is None:
        reached = np.ones(len(targets), dtype=bool)
    return targets, res.theta, reached


def _ik_figure(ctx, name, targets, pcl, free, bounded):
    """Fig. 7 or 8: the three IK runs along the paper's path, saved."""
    from ..plot import plot_ik  # lazy: plot: 10 more modules, loaded only when this runs

    fig = plot_ik(targets, {
        "PCL (paper): nearest of 8000 random poses": (pcl.theta, pcl.tip, None),
        "Newton, limits ignored (paper)": (free.theta, free.tip, _reached(free)),
        "Newton within the joint limits (condyle)": (bounded.theta, bounded.tip,
                                                     bounded.converged),
    }, title=f"IK of the paper's {name} ({len(targets)} points), simulation finger")
    fig_no = "7" if name == "heart" else "8"
    return ctx.save(fig, f"ik_{name}.png",
                    f"IK of the {name} (Fig. {fig_no}): desired against achieved path (top), "
                    "each point's fingertip error (middle; log scale for the root finder) and "
                    "the joint angles along the path (bottom), for the paper's point-cloud "
                    "look-up, the paper's root finding with the limits ignored, and condyle's "
                    "root finding within the joint limits. Targets not reached: red crosses "
                    "on the paths and errors, and a solid red band behind the joint angles "
                    "(its legend entry counts them).")


def _ik_rows(name, pcl, refined, free, bounded):
    """The table's rows of one IK experiment, with why the within-limits solve can be worse."""
    outside = int(np.count_nonzero(bounded.outside_limits))
    solved = bounded.residual[bounded.converged]
    exact_free = int(np.count_nonzero(free.residual <= free.tol))
    return (
        Row("largest fingertip error, point-cloud IK", PUBLISHED[f"pcl_{name}"],
            float(pcl.residual.max()), float(refined.residual.max()), unit="mm",
            procedure="nearest of 8000 random poses / the same, refined by Newton within "
                      "the limits and the coupling",
            note_if_worse=f"the refined solve keeps the joint limits and theta3 = alpha "
                          f"theta4: its largest error is at the {outside} targets reachable "
                          "only with the MCP hyperextended (theta2 < 0), which the paper's "
                          "uncoupled cloud comes nearer only by breaking the coupling."),
        Row("largest fingertip error, root-finding IK", PUBLISHED["analytic_ik"],
            float(free.residual.max()), float(solved.max()) if solved.size else None,
            unit="mm", procedure="Newton, limits ignored / Newton within the limits "
                                 "(the points it solves)",
            note_if_worse="both are exact to round-off; within the limits over the points "
                          "it solves."),
        Row("points solved exactly", f"{PUBLISHED[f'ik_points_{name}']} (limits not discussed)",
            float(exact_free),
            float(bounded.n_converged), fmt=".0f", lower_is_better=False,
            procedure="Newton, limits ignored / Newton within the limits",
            note_if_worse=f"fewer because it solves within the joint limits, which the paper "
                          f"gives but its solve ignores: the other {outside} targets need the "
                          "MCP hyperextended (theta2 < 0) and get the nearest pose within the "
                          "limits instead."),
    )


def ik_section(ctx, name, finger, run, spread, coupled, newton_ms):
    """The section of one of the paper's IK experiments (Fig. 7 or 8), from its runs.

    The runner runs the experiment (:func:`condyle.report.runner.run_ik_heart`,
    :func:`~condyle.report.runner.run_ik_circle`); this writes what it gives.

    Parameters
    ----------
    ctx : Context
        The run's context (the figure is saved in its folder).
    name : {"heart", "circle"}
        The paper's path.
    finger : Finger
        The finger solved (the paper's simulation finger).
    run : TrajectoryIK
        The path's four solves (``"pcl"``, ``"pcl_refine"``, ``"newton"``,
        ``"newton_free"``) on the uncoupled cloud of :data:`WORKSPACE_SAMPLES` poses drawn
        with :data:`SEED`.
    spread : sequence of float, length :data:`PCL_SEEDS`
        The point cloud's largest fingertip error over that many draws, mm.
    coupled : IKResult
        The point cloud's solve on a cloud drawn with the PIP-DIP coupling.
    newton_ms : float
        Wall time of one root-finding solve of the path, ms.

    Returns
    -------
    Result
    """
    targets = run.targets
    pcl, refined = run.results["pcl"], run.results["pcl_refine"]
    bounded, free = run.results["newton"], run.results["newton_free"]
    axis_error = float(np.max(np.abs(run.axis_errors("pcl"))))
    figure = _ik_figure(ctx, name, targets, pcl, free, bounded)
    n = len(targets)
    outside = int(np.count_nonzero(bounded.outside_limits))
    rows = _ik_rows(name, pcl, refined, free, bounded)
    paragraph = (
        f"The paper's {name}, {n} points (the paper counts {PUBLISHED[f'ik_points_{name}']}; "
        "its definitions include both ends), on the simulation finger (circular joints, "
        f"alpha = {finger.alpha:g}). The point-cloud look-up (Algorithm 3, the nearest of "
        f"{WORKSPACE_SAMPLES} random poses drawn as in Algorithm 1) misses by up to "
        f"{pcl.residual.max():.2f} mm, mean {pcl.residual.mean():.2f} mm, largest error on one "
        f"axis {axis_error:.2f} mm (the paper: {PUBLISHED[f'pcl_{name}']}; it does not say "
        "whether it plots distances or per-axis errors). The number depends on the draw: over "
        f"{PCL_SEEDS} clouds the largest error runs from {min(spread):.2f} to "
        f"{max(spread):.2f} mm, and a cloud drawn with the PIP-DIP coupling gives "
        f"{coupled.residual.max():.2f} mm. Root finding (eq. (10) for theta1, then Newton on "
        f"the coupled flexion chain) is exact to {free.residual.max():.1e} mm when the joint "
        "limits are ignored, as the paper ignored them. Within the limits it solves "
        f"{bounded.n_converged} of {n} points to {bounded.tol:g} mm"
        + (f"; the other {outside} need the MCP hyperextended (theta2 < 0) and get the "
           f"nearest pose within the limits, up to {bounded.residual.max():.2f} mm off"
           if outside else "")
        + ". A look-up refined by Newton is as exact as Newton"
        + (f" (so its {refined.residual.max():.2f} mm is those {outside} points: the "
           "uncoupled cloud comes closer to them only by breaking theta3 = alpha theta4)"
           if outside else "")
        + f". Newton solves the {n} points in {newton_ms:.0f} ms."
    )
    numbers = {"n_points": n, "newton_ms": newton_ms,
               "pcl": {"max_mm": pcl.residual.max(), "mean_mm": pcl.residual.mean(),
                       "max_axis_mm": axis_error, "max_over_seeds_mm": spread,
                       "coupled_max_mm": coupled.residual.max(), "message": pcl.message},
               "pcl_refined": {"max_mm": refined.residual.max(), "message": refined.message},
               "newton_free": {"max_mm": free.residual.max(), "message": free.message},
               "newton": {"converged": bounded.n_converged, "outside_limits": outside,
                          "max_mm": bounded.residual.max(), "message": bounded.message}}
    return Result(paragraph, rows=rows, figures=(figure,), numbers=numbers)


# ---------------------------------------------------------------------- animation
def run_animation(ctx):
    """The elliptic finger drawing the paper's heart, as a GIF."""
    from ..plot import animate_finger  # lazy: plot: 10 more modules, loaded only when this runs

    finger = Finger.paper_elliptic()
    targets, theta, reached = solve_trajectory(finger, "heart", "newton")
    path = animate_finger(finger, theta, ctx.out_dir / "heart.gif", targets=targets,
                          reached=reached, max_frames=ANIMATION_FRAMES, dpi=ANIMATION_DPI,
                          title="elliptic finger, heart", progress=ctx.progress)
    caption = ("The paper's elliptic finger following the heart (Newton IK within the joint "
               f"limits), {min(len(theta), ANIMATION_FRAMES)} frames of the {len(theta)} "
               "points: bones, ellipses, desired path and the fingertip's trace.")
    paragraph = (
        f"The heart again, on the elliptic finger this time: root finding solves "
        f"{int(reached.sum())} of {len(reached)} points within the joint limits. "
        "`condyle finger animate-path --trajectory heart -o heart.gif` makes the same "
        "picture for any finger, trajectory and IK method."
    )
    return Result(paragraph, figures=((path, caption),),
                  numbers={"frames": min(len(theta), ANIMATION_FRAMES),
                           "reached": int(reached.sum()), "points": len(reached)})
