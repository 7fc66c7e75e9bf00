"""The paper's experiments as the report runs them, and its published numbers.

Each ``run_*`` function takes a :class:`~condyle.report.runner.Context`,
calls condyle's public API (the experiment modules do the work; this module
only arranges their results for the report), saves its figures and returns a
:class:`~condyle.report.runner.Result`. :data:`EXPERIMENTS` lists them in the
paper's order.
"""

from __future__ import annotations

import numpy as np

from ..finger import Finger
from .runner import Experiment, Result, Row

__all__ = ["EXPERIMENTS", "PAPER_TITLE", "PUBLISHED"]

PAPER_TITLE = ("A Novel Approach to Model the Kinematics of Human Fingers Based on an "
               "Elliptic Multi-Joint Configuration")

#: The paper's published numbers, exactly as it prints them.
PUBLISHED = {
    "pcl_heart": "\u00b12 mm",  # "it has ±2 mm error for 'heart' trace"
    "pcl_circle": "maximum 6 mm",  # "and maximum 6 mm error for circle"
    "analytic_ik": "\"high accuracy, the error can be neglected\" (no number)",
    "dip_mse_ellipse": "0.0196",
    "dip_mse_circle": "0.0244",
    "dip_ratio": "81.7 %",
    "leap": "\"very high accuracy\" (no number printed)",
    "leap_circle_points": "160 points",
    "leap_square_points": "300 points",
    "workspace_samples": "around 8000",
}

#: Seed of every random draw in the report, so that two runs agree.
SEED = 20200
#: The paper's workspace size.
WORKSPACE_SAMPLES = 8000
#: The pose drawn in the finger figure, degrees (coupled: 21 = 7 * 3).
FINGER_POSE_DEG = (10.0, 20.0, 21.0, 3.0)
#: MODEL.md's check values: the paper finger, degrees in, mm out.
FK_CHECKS = (
    ((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 89.0)),
    ((10.0, -10.0, 20.0, 30.0), (14.3356234016, 12.3530405355, 81.3013603704)),
)


def _fmt3(v):
    return "(" + ", ".join(f"{x:.1f}" for x in v) + ")"


# ---------------------------------------------------------------------- the model (Figs. 2-4)
def run_model(ctx):
    """The elliptic joint and the finger drawn, elliptic beside circular; FK checks."""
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
    from ..plot import plot_workspace
    from ..workspace import sample_workspace

    circular = sample_workspace(Finger.paper(), WORKSPACE_SAMPLES, seed=SEED)
    elliptic = sample_workspace(Finger.paper_elliptic(), WORKSPACE_SAMPLES, seed=SEED)
    fig = plot_workspace(circular, compare=elliptic,
                         labels=("paper's simulation finger (circular joints)",
                                 "paper's elliptic set"))
    figure = ctx.save(fig, "workspace.png",
                      "The fingertip workspace (Fig. 6): 8000 random poses within the joint "
                      "limits, (a) the cloud in 3-D and (b)-(d) each tip coordinate against "
                      "each joint angle; the simulation finger's cloud beside the elliptic "
                      "set's, from the same angles.")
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


# ---------------------------------------------------------------------- DIP fit (Fig. 10)
def run_dip(ctx):
    """The DIP joint's circle and ellipse fits to the OptiTrack recording."""
    from ..experiments.dip import run_dip_experiment
    from ..plot import plot_joint_fit

    exp = run_dip_experiment(ctx.data("Data1.mat"))
    cp, ep, cm, em = exp.circle_paper, exp.ellipse_paper, exp.circle_metric, exp.ellipse_metric
    fits = {
        "circle, paper (rms radius)": cp,
        "ellipse, paper (its one equation)": ep,
        "ellipse, condyle (least squares of the error)": em,
    }
    fig = plot_joint_fit(
        exp.xy, {k: tuple(f.axes) for k, f in fits.items()},
        {k: f.errors for k, f in fits.items()},
        xlabel="x: fingertip - intermediate marker - 70 (mm)",
        ylabel="y: fingertip - intermediate marker - 45 (mm)",
        title=f"DIP joint: {len(exp.xy)} frames of Data1.mat (rows {exp.rows[0]}-"
              f"{exp.rows[1]}), centre of rotation from the skin creases")
    figure = ctx.save(fig, "dip_fit.png",
                      "The DIP fit (Fig. 10): (a) the fingertip about the DIP joint with the "
                      "paper's circle, the paper's ellipse and condyle's well-posed ellipse; "
                      "(b) each point's error (distance to the model point over its radius) "
                      "with the MSE of each fit.")
    solvers = ", ".join(f"{name} {fit.mse:.4f}" for name, fit in exp.paper_solvers.items())
    rows = (
        Row("MSE of the ellipse", PUBLISHED["dip_mse_ellipse"], ep.mse, em.mse,
            fmt=".4f", procedure="the paper's one equation for (a, b) from (10, 5) / "
                                 "least squares of the paper's error"),
        Row("MSE of the circle", PUBLISHED["dip_mse_circle"], cp.mse, cm.mse,
            fmt=".4f", procedure="rms radius / least squares of the paper's error"),
        Row("ellipse MSE over circle MSE", PUBLISHED["dip_ratio"],
            100 * exp.ratio_paper, 100 * exp.ratio_metric, unit="%", fmt=".1f",
            procedure="as above"),
        Row("the same ratio on held-out frames", "not done",
            100 * exp.cv_paper.ratio, 100 * exp.cv_metric.ratio, unit="%", fmt=".1f",
            procedure=f"{exp.cv_metric.circle.k}-fold contiguous cross-validation, "
                      "paper's fits / least squares"),
    )
    paragraph = (
        f"The fingertip relative to the intermediate phalanx, rows {exp.rows[0]}-{exp.rows[1]}, "
        "moved so that the centre of rotation is the origin, as the authors did. The paper's "
        f"circle (the rms radius, {cp.radius:.2f} mm) reproduces its MSE {cp.mse:.4f} "
        f"(published {PUBLISHED['dip_mse_circle']}). The paper's ellipse solves one equation "
        "for two semi-axes, so its answer is whatever the solver stops at: by solver, "
        f"{solvers}; MATLAB's Levenberg-Marquardt fallback gives {ep.mse:.4f} (published "
        f"{PUBLISHED['dip_mse_ellipse']}), a = {ep.axes[0]:.2f}, b = {ep.axes[1]:.2f} mm. "
        f"The published 81.7 % is not the ratio of the published MSEs "
        f"({0.0196 / 0.0244:.1%}). Fitting the semi-axes by least squares of the paper's own "
        f"error, a well-posed problem, gives MSE {em.mse:.4f} (a = {em.axes[0]:.2f}, "
        f"b = {em.axes[1]:.2f} mm), {100 * exp.ratio_metric:.1f} % of the best circle's "
        f"{cm.mse:.4f}. On held-out frames the ellipse keeps its lead: "
        f"{100 * exp.cv_metric.ratio:.1f} % of the circle's MSE in "
        f"{exp.cv_metric.circle.k}-fold cross-validation, so the gain is not over-fitting."
    )
    return Result(paragraph, rows=rows, figures=(figure,), numbers=exp.to_dict())


EXPERIMENTS = (
    Experiment("model", "The elliptic joint and the finger (Figs. 2-4)", run_model,
               label="model"),
    Experiment("workspace", "The fingertip workspace (Fig. 6)", run_workspace,
               label="workspace"),
    Experiment("dip", "The DIP joint fitted by a circle and an ellipse (Fig. 10)", run_dip,
               needs=("Data1.mat",), label="DIP fit (Fig. 10)"),
)
