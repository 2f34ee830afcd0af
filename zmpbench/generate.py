"""What ``zmpbench generate`` does (the command line parses, this runs): one generator on
one reference (a named scenario, a footstep plan file or a ZMP CSV), in open or closed
loop, optionally executed on a robot (whole-body or in physics); its trajectory written,
one line of metrics printed, and a figure drawn. Every check that can fail comes before
the run, so bad input costs nothing (exit 2), and an output that cannot be written at the
end keeps the result in a file that the message names (:mod:`zmpbench.outputs`)."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from zmpbench.errors import GeneratorUnavailable, UsageError
from zmpbench.outputs import check_output_file, write_or_keep


def generate(args: argparse.Namespace, params: dict) -> bool:
    """``zmpbench generate``: check every option and output before any work, build the
    model and the reference, run the generator (open or closed loop), write and print;
    True when the run completed, False when the generator failed (its error printed).
    Bad input raises UsageError (exit 2), before anything is computed."""
    from zmpbench.api import check_inputs, evaluate, plot, read_zmp_csv, summary, trajectory_frame
    from zmpbench.loop import run_loop
    from zmpbench.loopmodes import check_loop, loop_options
    from zmpbench.model import CartTable
    from zmpbench.planfiles import plan_file_reference
    from zmpbench.registry import get_class, make, unavailable_reason
    from zmpbench.robots import get_robot
    from zmpbench.runner import PARAMETER_ERROR, run
    from zmpbench.scenarios import get_scenario

    check_output_file(args.out, "--out")
    if args.robot or args.joints_out or args.physics or args.stabilizer:  # before any work
        from zmpbench.robots.execution import check_generate_options

        check_generate_options(args)
        if args.joints_out:
            check_output_file(args.joints_out, "--joints-out")
    if args.compare and not args.plot:
        raise UsageError("--compare goes with --plot FILE.png")
    for other_id in args.compare or []:
        get_class(other_id)  # an unknown id stops here, before any work
    if args.plot:
        check_output_file(args.plot, "--plot")
        if Path(args.plot).suffix.lower() not in (".png", ".svg", ".pdf"):
            raise UsageError(f"--plot {args.plot}: give a .png, .svg or .pdf file name")
    if args.convention and not args.footsteps:
        raise UsageError(
            "--convention goes with --footsteps; a named scenario takes it in its id "
            "(--scenario straight:stepped)"
        )
    if args.zmp_csv:
        reference = read_zmp_csv(args.zmp_csv)
        if args.dt is not None and abs(args.dt - reference.dt_s) > 1e-9:
            raise UsageError(
                f"--dt {args.dt} differs from the time step {reference.dt_s:.6g} s "
                f"of {args.zmp_csv}"
            )
        dt = reference.dt_s
    else:
        reference, dt = None, (args.dt if args.dt is not None else 0.005)
    height = args.com_height
    if height is None:  # the robot's own CoM height, else the default cart-table's
        height = get_robot(args.robot).com_height_m if args.robot else CartTable.com_height_m
    model = CartTable(com_height_m=height, gravity=args.gravity, dt_s=dt)
    if reference is None and args.footsteps:  # a plan file, sampled at the model's period
        reference = plan_file_reference(args.footsteps, args.convention or "ramped", model.dt_s)
    elif reference is None:  # a named scenario, sampled at the model's period
        scenario = "+".join([args.scenario, *(args.disturb or [])])
        reference = get_scenario(scenario, model.dt_s)
    loop, disturbances = loop_options(reference, bool(args.scenario), args.disturb, args.loop)
    kick = None
    if args.physics:  # a kick is given to the simulated robot; nothing else applies there
        from zmpbench.robots.execution import physics_kick

        kick = physics_kick(reference, disturbances)
    reason = unavailable_reason(args.generator, imports=True)  # a broken package too
    if reason:
        raise GeneratorUnavailable(f"generator {args.generator!r} cannot run here: {reason}")
    generator = make(args.generator, **params)
    steps_out = footsteps_file(args.out) if getattr(generator, "places_footsteps", False) else None
    if steps_out is not None:
        check_output_file(steps_out, "--out (its footsteps file)")
    check_loop(reference, loop, disturbances, generator, args.generator)
    check_inputs(args.generator, generator, reference, model)
    undisturbed = make(args.generator, **params) if loop == "feedback" else None
    with warnings.catch_warnings(record=True):  # the run keeps them: printed below
        if loop == "open":
            traj = run(generator, reference, model)
        else:
            traj = run_loop(
                generator, reference, model, loop, disturbances, args.k_xi, None, undisturbed
            )
    for message in traj.extras.get("warnings", []):
        print(f"zmpbench: warning: {args.generator}: {message}", file=sys.stderr)
    if traj.status == "skipped":  # an optional package or back end missing here
        raise UsageError(f"{args.generator} cannot run here: {traj.error}")
    if traj.error.startswith(PARAMETER_ERROR):  # a parameter that does not fit this model
        raise UsageError(f"{args.generator}: {traj.error.removeprefix(PARAMETER_ERROR)}")
    if not traj.ok:
        print(f"zmpbench: {args.generator} failed: {traj.error}", file=sys.stderr)
        return False
    out = trajectory_frame(traj, model)
    if args.robot:  # the multibody ZMP and joints, or the walk in physics (zmpbench.robots)
        from zmpbench.robots.execution import robot_outputs

        pattern = traj
        if args.physics and loop != "open":  # the simulated robot closes its own loop
            pattern = run(make(args.generator, **params), reference, model)
        out, note = robot_outputs(pattern, reference, model, out, args, kick)
        print(note)
    write_or_keep(lambda to: out.to_csv(to, index=False, float_format="%.10g"), args.out, "--out")
    print(f"wrote {len(out)} samples to {args.out}")
    if steps_out is not None and "footsteps" in traj.extras:
        table = footsteps_frame(reference, traj.extras["footsteps"])
        write = lambda to: table.to_csv(to, index=False, float_format="%.10g")  # noqa: E731
        write_or_keep(write, steps_out, "--out (its footsteps file)")
        print(f"wrote the {len(table)} footsteps it chose to {steps_out}")
    print(summary(evaluate(traj, reference, model)))
    if args.plot:
        others = []
        for other_id in args.compare or []:  # overlaid on the same plan, at their defaults
            other = run(make(other_id), reference, model)
            if other.ok:
                others.append(other)
            else:
                print(f"zmpbench: {other_id} failed, not drawn: {other.error}", file=sys.stderr)
        draw = lambda path: plot(traj, reference, path, model, others=others)  # noqa: E731
        write_or_keep(draw, args.plot, "--plot")
        print(f"figure: {args.plot}")
    return True


def footsteps_file(out: str | Path) -> Path:
    """Where ``generate`` writes the footsteps a generator chose beside ``--out FILE``:
    FILE with the suffix ``.footsteps.csv`` (``walk.csv`` -> ``walk.footsteps.csv``)."""
    out = Path(out)
    return out.with_name(f"{out.stem}.footsteps.csv")


def footsteps_frame(reference, footsteps: list):
    """The footsteps table: step (1-based), foot (left/right), x_plan, y_plan, yaw [m,
    rad] as planned and x, y [m] where the generator placed them."""
    import pandas as pd

    plan = reference.plan
    moving = plan.first_swing
    rows = []
    for i, (step, (x, y)) in enumerate(zip(plan.steps, footsteps, strict=True), start=1):
        rows.append((i, moving, step.foot.x, step.foot.y, step.foot.yaw, x, y))
        moving = "right" if moving == "left" else "left"
    return pd.DataFrame(rows, columns=["step", "foot", "x_plan", "y_plan", "yaw", "x", "y"])
