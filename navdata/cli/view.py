"""`navdata view DATASET`: look at dataset episodes in Rerun, or as a PNG."""

from __future__ import annotations

import argparse
import logging
import os
from pathlib import Path
from typing import Any

from navdata.cli import CLIError, image_file, int_arg, output_file

log = logging.getLogger(__name__)


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "view", help="show dataset episodes in the Rerun viewer, an .rrd file or a PNG",
        description="Show episodes of a dataset: the world, the robot and its heading, the "
        "goal, the trajectory so far, the scan at its real ranges, and time series of the "
        "action, the reward terms, the return and the minimum range. Opens the Rerun viewer "
        "when a display exists and neither --save nor --png is given; otherwise writes an "
        ".rrd (open it with `rerun FILE.rrd`).")
    p.add_argument("dataset", help="dataset directory (or, with --png, an .rrd recording to "
                   "draw one frame of)")
    p.add_argument("--episode", action="append", default=None, metavar="K",
                   help="episode index (repeatable; default: 0)")
    p.add_argument("--save", default=None, metavar="OUT.rrd",
                   help="write a Rerun recording (default: open the viewer, or without a "
                   "display write ./<dataset name>.rrd)")
    p.add_argument("--layout", default="sequential", choices=("sequential", "side-by-side"),
                   help="several episodes one after another or side by side")
    p.add_argument("--png", default=None, metavar="OUT.png",
                   help="draw the episodes' trajectories and one scan on the map (.png, .svg, "
                   ".pdf or .jpg; default: no picture)")
    p.add_argument("--frame", default="-1", metavar="T",
                   help="frame whose scan the picture shows (default: -1, the final scan)")
    p.add_argument("--around", default=None, metavar="M",
                   help="picture of an .rrd: add a panel of +-M metres around the robot "
                   "(default: none)")
    p.set_defaults(func=_view)


def _view(args: argparse.Namespace) -> int:
    from navdata.dataset.format import DatasetFormatError
    from navdata.sources import load
    from navdata.viz.frames import from_dataset
    from navdata.viz.record import has_display

    frame = _signed_int(args.frame, "--frame")
    if Path(args.dataset).suffix.lower() == ".rrd":
        return _render_rrd(args, frame)
    if args.around is not None:
        raise ValueError("--around applies to the PNG of an .rrd recording")
    picks = [int_arg(e, "--episode", 0) for e in (args.episode or ["0"])]
    save = recording_file(args.save, "--save") if args.save else None
    png = image_file(args.png, "--png") if args.png else None
    try:
        ds = load(args.dataset)
    except DatasetFormatError as e:
        raise ValueError(f"{args.dataset}: not a navdata dataset ({e})") from None
    if len(ds) == 0:
        raise ValueError(f"{args.dataset} has no episodes")
    for k in picks:
        if k >= len(ds):
            raise ValueError(f"--episode {k} out of range: {args.dataset} has {len(ds)} "
                             f"episodes (0..{len(ds) - 1})")
    episodes = [from_dataset(ds, k) for k in picks]
    if png is not None:
        from navdata.viz.png import save_episodes_png

        save_episodes_png(episodes, png, frame=frame)
        print(f"wrote {png}")
        if save is None:
            return 0
    from navdata.viz.record import require_rerun, write_episodes

    require_rerun()
    spawn = save is None and has_display()
    if save is None and not spawn:
        save = recording_file(f"{Path(args.dataset).resolve().name}.rrd", "--save")
        log.info("no display: writing %s instead of opening the viewer", save)
    n = write_episodes(episodes, save, layout=args.layout, spawn=spawn)
    if save is not None:
        print(f"wrote {save} ({len(episodes)} episodes, {n} frames); open it with "
              f"`rerun {save}`")
    return 0


def check_record_option(text: str | Path | None, backend: str) -> None:
    """Fail early on a bad ``--record``: the recording re-simulates on the kinematic
    backend only, needs rerun, and its output path must be writable."""
    if text is None:
        return
    if backend != "kinematic":
        raise ValueError("--record re-simulates on the kinematic backend only: drop it with "
                         f"--backend {backend}")
    from navdata.viz.record import require_rerun

    require_rerun()
    recording_file(text, "--record")


def recording_file(text: str | Path, option: str) -> Path:
    """An output .rrd path, checked before any work as every output file is
    (`navdata.cli.output_file`: its directory exists, it is no directory or device), and
    writable there (probed with an empty file that is removed again)."""
    path = output_file(text, option, suffixes=(".rrd",))
    probe = path.with_name(f".{path.name}.probe-{os.getpid()}")
    try:
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise CLIError(f"{option}: cannot write {str(text)!r} ({e.strerror or e})") from None
    return path


def _signed_int(text: str, what: str) -> int:
    try:
        return int(str(text), 10)
    except ValueError:
        raise ValueError(f"{what} must be an integer, got {text!r}") from None


def _render_rrd(args: argparse.Namespace, frame: int) -> int:
    """`navdata view REC.rrd --png OUT.png`: draw one frame of a recording's map."""
    from navdata.viz.render import render_frame

    if args.png is None or args.save is not None:
        raise ValueError("an .rrd input needs --png (and no --save): it draws one frame")
    if not Path(args.dataset).is_file():
        raise ValueError(f"recording not found: {args.dataset}")
    if args.episode and len(args.episode) > 1:
        raise ValueError("an .rrd input takes at most one --episode (side-by-side prefix)")
    prefix = f"episode_{int_arg(args.episode[0], '--episode', 0)}/" if args.episode else ""
    around = None
    if args.around is not None:
        try:
            around = float(args.around)
        except ValueError:
            raise ValueError(f"--around must be a number of metres, got {args.around!r}"
                             ) from None
        if not around > 0:
            raise ValueError(f"--around must be positive, got {args.around!r}")
    png = image_file(args.png, "--png")
    render_frame(args.dataset, frame if frame >= 0 else 2**62, png, prefix=prefix,
                 around=around, title=f"{Path(args.dataset).name}, "
                 f"{'frame ' + str(frame) if frame >= 0 else 'last frame'}")
    print(f"wrote {png}")
    return 0
