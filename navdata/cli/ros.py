"""`navdata import-bag | export-bag`: ROS bags in and out (thin verbs over `navdata.ros`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from navdata.cli import CLIError


def register(subparsers: argparse._SubParsersAction) -> None:
    i = subparsers.add_parser(
        "import-bag", help="import ROS 1 / ROS 2 bags of a real robot as a dataset",
        description="Import ROS bags (ROS 1 .bag, ROS 2 sqlite3 or mcap; needs navdata[ros]) "
        "as a navdata LeRobot v3 dataset of real episodes (source: real): frames every --dt "
        "s, scans resampled to the dataset's beams, odometry interpolated, the command in "
        "force as the action, episodes split at each goal, gap and --split-every. "
        "See docs/ros.md.")
    i.add_argument("bags", nargs="+", type=Path, metavar="BAG",
                   help="bags (each its own recording): .bag file, ROS 2 bag directory, "
                   ".db3 or .mcap")
    i.add_argument("--out", type=Path, required=True, help="output dataset directory (new)")
    i.add_argument("--scan", default="/scan", help="sensor_msgs/LaserScan topic")
    i.add_argument("--odom", default="/odom", help="nav_msgs/Odometry topic")
    i.add_argument("--cmd-vel", default="/cmd_vel",
                   help="geometry_msgs/Twist or TwistStamped topic (the actions)")
    i.add_argument("--goal", default=None,
                   help="PoseStamped or move_base action goal topic (default: the first of "
                   "/goal_pose, /move_base_simple/goal, /move_base/goal in the bag)")
    i.add_argument("--goal-from", choices=("topic", "final-pose"), default="topic",
                   help="goals from the goal topic, or each episode's final pose")
    i.add_argument("--dt", type=float, default=0.5,
                   help="control period = frame period [s]; 1/dt a whole number")
    i.add_argument("--max-gap", type=float, default=1.0,
                   help="split episodes at gaps longer than this in scans or odometry [s]")
    i.add_argument("--split-every", type=float, default=None,
                   help="split episodes every this many seconds (default: no time split)")
    i.add_argument("--max-jump", type=float, default=1.0,
                   help="largest odometry step between messages [m]; more is an error")
    i.add_argument("--collision-margin", type=float, default=None,
                   help="collision when min(scan) < robot radius + margin [m] (default: "
                   "v_max·dt/substeps = 0.011, one simulator sub-step)")
    i.add_argument("--clock", choices=("header", "bag"), default="header",
                   help="message times: header stamps, or the recording time")
    i.add_argument("--scan-offset", type=float, default=0.0,
                   help="yaw of the laser in the robot frame [rad]")
    i.add_argument("--scan-flipped", action="store_true", help="laser mounted upside down")
    i.add_argument("--v-max", type=float, default=None,
                   help="robot top speed [m/s] (default: 0.22, TurtleBot3 Burger)")
    i.add_argument("--w-max", type=float, default=None,
                   help="robot top turn rate [rad/s] (default: 2.84)")
    i.set_defaults(func=_import)

    e = subparsers.add_parser(
        "export-bag", help="write a dataset episode as a ROS 2 bag (mcap) for RViz/Foxglove",
        description="Write one episode (simulated or real) as a ROS 2 bag: LaserScan, "
        "Odometry, TF, the goal, the command and the world's walls as a MarkerArray.")
    e.add_argument("dir", type=Path, help="dataset directory")
    e.add_argument("--episode", type=int, required=True, help="episode index")
    e.add_argument("--out", type=Path, required=True, help="bag directory to create (new)")
    e.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap",
                   help="ROS 2 storage plugin")
    e.set_defaults(func=_export)


def _import(args: argparse.Namespace) -> int:
    import dataclasses

    from navdata.ros import ImportOptions, Topics, import_bags
    from navdata.sim.config import RobotConfig, SimConfig

    robot = RobotConfig()
    if args.v_max is not None or args.w_max is not None:
        robot = dataclasses.replace(robot, v_max=args.v_max or robot.v_max,
                                    w_max=args.w_max or robot.w_max)
    opts = ImportOptions(
        topics=Topics(scan=args.scan, odom=args.odom, cmd_vel=args.cmd_vel, goal=args.goal),
        dt=args.dt, max_gap=args.max_gap, split_every=args.split_every,
        goal_from=args.goal_from, max_jump=args.max_jump,
        collision_margin=args.collision_margin, clock=args.clock,
        scan_offset=args.scan_offset, scan_flipped=args.scan_flipped,
        sim=SimConfig(robot=robot, dt=args.dt))
    print(import_bags(args.bags, args.out, opts))
    return 0


def _export(args: argparse.Namespace) -> int:
    from navdata.ros import export_bag

    if not args.dir.is_dir():
        raise CLIError(f"{args.dir}: no such dataset directory")
    print(export_bag(args.dir, args.episode, args.out, storage=args.storage))
    return 0
