"""``skfsi snap``: the snapping threshold of a scene per model level."""

from __future__ import annotations

import argparse
import functools
import os
from collections.abc import Sequence

from ..hierarchy import model_level
from ..progress import Progress
from ..result import Output, outputs
from ..scene import Scene
from .command import Command
from .files import _write, plot_file, vtu_file, vtu_names
from .flags import (
    _modes,
    add_scene_arguments,
    coupling_arguments,
    coupling_options,
    modes_argument,
    scene_inputs,
)
from .output import Result, _said_in_flow_rates, _warn, print_report, print_table

#: The files ``skfsi snap`` writes, after its result.
_SNAP_FILES: tuple[Output, ...] = (
    Output("plot", "", "the figure written (with --plot)"),
    Output("vtu", "", "the files written (with --vtu): the flow and the shell at each threshold"),
)


def snap_outputs() -> tuple[Output, ...]:
    """``skfsi snap``'s outputs: the scene's, then per level the outputs of a
    :class:`~skfsi.coupling.Threshold` (its metadata) and ``snaps_at_Q``, then the rest."""
    from ..coupling.levels import THRESHOLD_OUTPUTS
    from ..reports import LevelChoice, SnapScene

    per_level = [Output(f"levels.L.{o.key}", o.unit, o.doc) for o in THRESHOLD_OUTPUTS]
    per_level.append(
        Output("levels.L.snaps_at_Q", "", "whether the scene's flow rate reaches this Q_cr")
    )
    levels = Output(
        "levels",
        "",
        'per level L ("0" closed form, "1" shell under the disk\'s FE pressure, "2" '
        'coupled pressure, "3" coupled pressure and shear): its threshold, levels.L.*',
    )
    return (
        *outputs(SnapScene),
        levels,
        *per_level,
        *outputs(LevelChoice),
        *_SNAP_FILES,
    )


def _snap_arguments(p: argparse.ArgumentParser) -> None:
    add_scene_arguments(p)
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--level",
        type=int,
        nargs="+",
        choices=(0, 1, 2, 3),
        default=None,
        metavar="level",
        help="model levels, any of 0 (closed form), 1 (shell under the disk's FE pressure), "
        "2 (two-way coupled, pressure), 3 (two-way coupled, pressure and shear); default all",
    )
    g.add_argument(
        "--within",
        type=float,
        default=None,
        metavar="within",
        help="instead of --level: the cheapest level whose threshold is within this "
        "fraction of level 3's (from the deviations measured over the Fig. 4 grid)",
    )
    coupling_arguments(p)
    modes_argument(p, "each level's path (levels 1-3)")
    p.add_argument(
        "--axisymmetric",
        action="store_true",
        help="levels 1-3: the axisymmetric path's fold as the threshold (no harmonic check "
        "unless --modes); default: each level checks its path for harmonic "
        "bifurcation and, where a wave number n crosses first, follows the ovalised "
        "branch to its own snap (levels 2, 3: coupled to the flow on its m = 0 part; "
        "Q_cr_ml_min; the fold stays as axisymmetric_Q_cr_ml_min)",
    )
    p.add_argument(
        "--flow-response",
        action="store_true",
        help="with --modes, levels 2, 3: add the flow's own response to each mode's shape "
        "to the harmonic tangents (skfsi.coupling.flow_stiffness; JSON flow_response true); "
        "it moves the first crossing by <= 0.1 %% on the shells measured "
        "(validation/harmonic_flow.py) and costs ~100x the check; default: each state's "
        "traction held as a follower load",
    )
    p.add_argument(
        "--plot",
        metavar="FILE",
        type=plot_file,
        default=None,
        help="write the flow rate along the coupled path, the shapes and the traction at "
        "the threshold (PNG, PDF, SVG, ...)",
    )
    p.add_argument(
        "--vtu",
        metavar="PATH",
        type=vtu_file,
        default=None,
        help="write PATH/snap-level<L>.vtu per level 1-3 for a folder (PATH.vtu for one "
        "level, PATH-level<L>.vtu for more): the flow (P2 velocity, pressure; SI) around the "
        "deformed shell at the threshold and the shell's meridian with the flow's traction "
        "(meshio, ParaView; skfsi.coupling.export), and beside each the shell's mid-surface "
        "in 3-D with its displacement, <name>-shell3d.vtu (the ovalised state where level 1 "
        "follows the ovalised branch)",
    )


def _snap_run(args: argparse.Namespace) -> Result:
    from ..coupling import cheapest_level, predict_threshold
    from ..coupling.coupled import CouplingError
    from ..reports import LevelChoice, SnapScene

    levels = sorted(set(args.level or (0, 1, 2, 3)))
    lab, scene = scene_inputs(args, levels if args.within is None else (0, 1, 2, 3))
    options = coupling_options(args)
    bound = None
    if args.within is not None:
        level, bound = cheapest_level(scene, args.within)
        levels = [level]
    modes = _modes(args)
    results = {}
    with Progress(len(levels), "snap", unit="levels", keep=False) as bar:
        for lv in levels:
            level = model_level(lv)
            bar.note(f"level {lv}, {level.name}")
            # level 0 has no path to check: its harmonic keys stay null
            m = modes if level.shell_path else None
            try:
                results[lv] = predict_threshold(
                    scene,
                    lv,
                    options=options,
                    modes=m,
                    axisymmetric=args.axisymmetric,
                    flow_response=args.flow_response,
                )
            except CouplingError as exc:
                raise _said_in_flow_rates(exc, scene) from None
            bar.update()
    out: Result = SnapScene.of(scene, lab["theta-deg"]).as_dict()
    out["levels"] = {str(lv): r.as_dict() for lv, r in results.items()}
    if bound is not None:  # the chosen level's largest measured deviation
        out.update(LevelChoice(args.within, bound).as_dict())
    for lv, r in results.items():
        # does the scene's own flow rate exceed this level's threshold?
        out["levels"][str(lv)]["snaps_at_Q"] = bool(scene.flow.Umax >= r.Umax_cr)
    if args.vtu:
        _snap_vtu(args.vtu, scene, results, options, out)
    if args.plot:
        from ..plot import snap_chart

        _write("plot", args.plot, lambda: snap_chart(scene, results, args.plot), out)
    return out


def _snap_vtu(target: str, scene: Scene, results: dict, options, out: Result) -> None:
    """``--vtu PATH``: one file per level with a shape (levels 1-3), :func:`vtu_names`."""
    from ..coupling.export import threshold_flow, write_threshold_vtu

    if 0 in results:
        _warn("level 0 (the closed form) has no shape at its threshold: no VTU file for it")
    shaped = [lv for lv, r in results.items() if r.shape is not None]
    names = vtu_names(target, "snap", [f"level{lv}" for lv in shaped])
    for lv, path in zip(shaped, names, strict=True):
        r = results[lv]
        if path.startswith(os.path.join(target, "")):  # a folder: made as --out is
            os.makedirs(target, exist_ok=True)
        sol = threshold_flow(scene, r, options.mesh)
        write = functools.partial(write_threshold_vtu, path, scene, r, sol)
        _write("vtu", path, write, out, many=True)
        if r.surface is not None:  # the shell in 3-D beside it (ovalised where it is)
            shell = os.path.splitext(path)[0] + "-shell3d.vtu"
            _write("vtu", shell, functools.partial(r.surface.write_vtu, shell), out, many=True)


#: The per-level outputs the report puts in its table (the rest of them: ``--json``).
_TABLE = ("Q_cr_ml_min", "cauchy_cr", "w_cr_over_R", "seconds", "model")


def _snap_report(title: str, result: Result, outputs: Sequence[Output]) -> None:
    levels = result.pop("levels")
    print_report(title, result, [o for o in outputs if not o.key.startswith("levels")])
    per_level = {o.key.removeprefix("levels.L."): o for o in outputs}
    print_table(
        [Output("level")] + [per_level[k]._replace(key=k) for k in _TABLE],
        [[lv] + [r[k] for k in _TABLE] for lv, r in levels.items()],
    )
    for lv, r in levels.items():
        if r.get("axisymmetric_holds") is None:
            continue
        if r["axisymmetric_holds"]:
            verdict = f"axisymmetric up to the threshold (n = 1-{r['modes_scanned']} checked)"
        else:
            verdict = (
                f"n = {r['asymmetric_n']} becomes unstable first, at "
                f"{r['asymmetric_Q_cr_ml_min']:.4g} mL/min"
            )
        print(f"  level {lv}: {verdict}")
    for lv, r in levels.items():
        if r.get("snap_n"):
            print(
                f"  level {lv}: the ovalised branch (n = {r['snap_n']}) snaps at "
                f"{r['Q_cr_ml_min']:.4g} mL/min ({r['snap_end']}); the axisymmetric fold "
                f"{r['axisymmetric_Q_cr_ml_min']:.4g} mL/min"
            )


COMMAND = Command(
    "snap",
    "snapping threshold of a scene per model level, up to the two-way coupled FSI",
    _snap_arguments,
    _snap_run,
    snap_outputs,
    _snap_report,
)
