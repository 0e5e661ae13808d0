"""`navdata view DATASET`: look at dataset episodes in Rerun, or as a PNG."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from navdata.cli import int_arg

log = logging.getLogger(__name__)


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "view", help="show dataset episodes in the Rerun viewer, an .rrd file or a PNG",
        description="Show episodes of a dataset: the world, the robot and its heading, the "
        "goal, the trajectory so far, the scan at its real ranges, and time series of the "
        "action, the reward terms, the return and the minimum range. Opens the Rerun viewer "
        "when a display exists and neither --save nor --png is given; otherwise writes an "
        ".rrd (open it with `rerun FILE.rrd`).")
    p.add_argument("dataset", help="dataset directory")
    p.add_argument("--episode", action="append", default=None, metavar="K",
                   help="episode index (repeatable; default 0)")
    p.add_argument("--save", default=None, metavar="OUT.rrd", help="write a Rerun recording")
    p.add_argument("--layout", default="sequential", choices=("sequential", "side-by-side"),
                   help="several episodes one after another (default) or side by side")
    p.add_argument("--png", default=None, metavar="OUT.png",
                   help="draw the episodes' trajectories and one scan on the map (matplotlib)")
    p.add_argument("--frame", default="-1", metavar="T",
                   help="frame whose scan the PNG shows (default -1: the final scan)")
    p.set_defaults(func=_view)


def _view(args: argparse.Namespace) -> int:
    from navdata.dataset.format import DatasetFormatError
    from navdata.dataset.reader import load
    from navdata.viz.frames import from_dataset
    from navdata.viz.record import check_output, has_display

    frame = _signed_int(args.frame, "--frame")
    picks = [int_arg(e, "--episode", 0) for e in (args.episode or ["0"])]
    save = check_output(args.save, ".rrd") if args.save else None
    png = check_output(args.png, ".png") if args.png else None
    try:
        ds = load(args.dataset)
    except DatasetFormatError as e:
        raise ValueError(f"{args.dataset}: not a navdata dataset ({e})") from None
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
        save = check_output(Path(f"{Path(args.dataset).resolve().name}.rrd"), ".rrd")
        log.info("no display: writing %s instead of opening the viewer", save)
    n = write_episodes(episodes, save, layout=args.layout, spawn=spawn)
    if save is not None:
        print(f"wrote {save} ({len(episodes)} episodes, {n} frames); open it with "
              f"`rerun {save}`")
    return 0


def _signed_int(text: str, what: str) -> int:
    try:
        return int(str(text), 10)
    except ValueError:
        raise ValueError(f"{what} must be an integer, got {text!r}") from None
