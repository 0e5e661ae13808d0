#!/usr/bin/env python3
"""A navdata policy as a ROS 2 node: /scan + /odom + /goal_pose in, /cmd_vel out.

A thin rclpy shell around `navdata.deploy.PolicyAdapter` (all the logic, tested without
ROS in tests/ros): every control period (the dataset's 0.5 s by default) it publishes
the policy's (v, ω) for the latest scan, odometry and goal; nothing until all three have
arrived; (0, 0) once the goal is reached. Goals in another frame than the odometry's are
transformed with tf2 (map -> odom from AMCL / slam_toolbox).

Run (a sourced ROS 2 installation, navdata installed in the same Python):

    python3 scripts/ros2_policy_node.py --weights actor.safetensors [--config actor.json]
        [--period 0.5] [--scan /scan] [--odom /odom] [--goal /goal_pose] [--cmd /cmd_vel]
        [--scan-offset 0.0] [--scan-flipped] [--v-max 0.22] [--w-max 2.84]

then send a goal, e.g. RViz's "2D Goal Pose" or
``ros2 topic pub --once /goal_pose geometry_msgs/PoseStamped "{header: {frame_id: odom},
pose: {position: {x: 2.0, y: 0.5}}}"``. docs/ros.md has the details.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--weights", required=True, help="weights-only policy (.safetensors)")
    p.add_argument("--config", default=None, help="its JSON config (default: beside it)")
    p.add_argument("--period", type=float, default=0.5, help="control period [s]")
    p.add_argument("--scan", default="/scan")
    p.add_argument("--odom", default="/odom")
    p.add_argument("--goal", default="/goal_pose")
    p.add_argument("--cmd", default="/cmd_vel")
    p.add_argument("--scan-offset", type=float, default=0.0, help="laser yaw in the robot frame")
    p.add_argument("--scan-flipped", action="store_true", help="laser mounted upside down")
    p.add_argument("--v-max", type=float, default=None, help="top speed [m/s] (default 0.22)")
    p.add_argument("--w-max", type=float, default=None, help="top turn rate [rad/s] (2.84)")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    import rclpy  # ROS 2: not installable from PyPI, hence a script and not a module
    from geometry_msgs.msg import PoseStamped, Twist
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import LaserScan

    from navdata.deploy import PolicyAdapter
    from navdata.sim.config import RobotConfig, SimConfig

    robot = RobotConfig()
    robot = dataclasses.replace(robot, v_max=args.v_max or robot.v_max,
                                w_max=args.w_max or robot.w_max)
    adapter = PolicyAdapter.from_weights(args.weights, args.config,
                                         sim=SimConfig(robot=robot),
                                         scan_offset=args.scan_offset,
                                         scan_flipped=args.scan_flipped)

    class PolicyNode(Node):
        def __init__(self) -> None:
            super().__init__("navdata_policy")
            self.create_subscription(LaserScan, args.scan, adapter.on_scan,
                                     qos_profile_sensor_data)
            self.create_subscription(Odometry, args.odom, adapter.on_odom, 10)
            self.create_subscription(PoseStamped, args.goal, self.on_goal, 10)
            self.pub = self.create_publisher(Twist, args.cmd, 10)
            self.create_timer(args.period, self.tick)
            self.tf = None
            try:
                import tf2_geometry_msgs  # noqa: F401  (registers PoseStamped transforms)
                from tf2_ros import Buffer, TransformListener

                self.tf = Buffer()
                self._listener = TransformListener(self.tf, self)
            except ImportError:
                self.get_logger().warn("tf2_ros not found: goals must be in the odom frame")

        def on_goal(self, msg: PoseStamped) -> None:
            frame = adapter.odom_frame or "odom"
            if msg.header.frame_id.lstrip("/") not in ("", frame) and self.tf is not None:
                try:
                    msg = self.tf.transform(msg, frame)
                except Exception as e:  # tf2 raises several exception types
                    self.get_logger().error(f"goal in {msg.header.frame_id!r}: {e}")
                    return
            try:
                adapter.on_goal(msg)
            except ValueError as e:
                self.get_logger().error(str(e))
                return
            self.get_logger().info(f"goal ({msg.pose.position.x:.2f}, "
                                   f"{msg.pose.position.y:.2f}) in {frame}")

        def tick(self) -> None:
            cmd = adapter.command()
            if cmd is None:
                return
            out = Twist()
            out.linear.x, out.angular.z = cmd
            self.pub.publish(out)

    rclpy.init()
    node = PolicyNode()
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.pub.publish(Twist())  # stop the robot
        node.destroy_node()
        rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
