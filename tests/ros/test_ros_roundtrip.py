"""Simulated episodes -> `export-bag` -> `import-bag` give back the same states (within
1e-3 m per beam: here exactly), actions (within float32 rounding) and rewards; the
`PolicyAdapter` replaying an exported bag sees the imported states and commands what the
weights-only evaluator computes on them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from navdata.cli import main
from navdata.dataset import generate, load, validate
from navdata.deploy import PolicyAdapter, action_to_command
from navdata.ros import export_bag, import_bags

EPISODES = 4


@pytest.fixture(scope="module")
def sim_ds(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sim") / "ds"
    generate("smoke-v1", EPISODES, out, workers=1, progress=False)
    return out


@pytest.fixture(scope="module")
def bags(sim_ds: Path, tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    d = tmp_path_factory.mktemp("bags")
    return [export_bag(sim_ds, i, d / f"ep{i}") for i in range(EPISODES)]


def test_round_trip_states_actions_rewards(sim_ds, bags, tmp_path):
    out = import_bags(bags, tmp_path / "real")
    assert validate(out) == []
    sim, real = load(sim_ds), load(out)
    assert len(real) == len(sim)
    causes = set()
    for i in range(len(sim)):
        a, b = sim.episode(i), real.episode(i)
        assert len(a.action) == len(b.action)
        assert np.abs(a.state[:, :36] - b.state[:, :36]).max() <= 1e-3
        assert np.abs(a.state - b.state).max() <= 1e-5
        np.testing.assert_allclose(b.action, a.action, rtol=0, atol=np.finfo(np.float32).eps)
        np.testing.assert_allclose(b.reward, a.reward, atol=1e-6)
        assert np.array_equal(a.cause, b.cause)
        np.testing.assert_allclose(b.goal, a.goal)
        causes.add(int(a.cause[-1]))
    assert {2, 3} <= causes  # collisions and truncations both survive the trip


def test_export_bag_cli_and_walls(sim_ds, tmp_path, capsys):
    from rosbags.highlevel import AnyReader

    bag = tmp_path / "ep0_db3"
    assert main(["export-bag", str(sim_ds), "--episode", "0", "--out", str(bag),
                 "--storage", "sqlite3"]) == 0
    with AnyReader([bag]) as r:
        topics = {c.topic: c.msgtype for c in r.connections}
        walls = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages()
                 if c.topic == "/navdata/walls"]
    assert topics == {"/scan": "sensor_msgs/msg/LaserScan", "/odom": "nav_msgs/msg/Odometry",
                      "/tf": "tf2_msgs/msg/TFMessage", "/tf_static": "tf2_msgs/msg/TFMessage",
                      "/cmd_vel": "geometry_msgs/msg/Twist",
                      "/goal_pose": "geometry_msgs/msg/PoseStamped",
                      "/navdata/walls": "visualization_msgs/msg/MarkerArray"}
    world = load(sim_ds).world(0)
    assert len(walls[0].markers[0].points) == 2 * len(world.segments)
    assert main(["export-bag", str(sim_ds), "--episode", "9", "--out",
                 str(tmp_path / "x")]) == 2
    assert "--episode 9 is not in 0..3" in capsys.readouterr().err


def test_adapter_replays_a_bag(sim_ds, bags, tmp_path):
    from rosbags.highlevel import AnyReader

    from navdata.eval.mlp import MLPPolicy, random_mlp_weights, save_mlp

    layers = [40, 64, 64, 2]
    cfg = {"architecture": "mlp", "layers": layers}
    weights = random_mlp_weights(layers, seed=3)
    path = save_mlp(tmp_path / "actor.safetensors", weights, cfg)
    adapter = PolicyAdapter.from_weights(path)
    reference = MLPPolicy(weights, cfg)
    real = load(import_bags(bags[:1], tmp_path / "real"))
    ep = real.episode(0)
    want_states = np.vstack([ep.state, ep.next_state[-1:]])
    states, commands = [], []
    with AnyReader([bags[0]]) as r:
        pending: dict[str, bool] = {}
        stamp = None
        for c, t, raw in r.messages():
            if stamp is not None and t != stamp and pending.get("/odom"):
                states.append(adapter.state())
                commands.append(adapter.command())
                pending = {}
            stamp = t
            msg = r.deserialize(raw, c.msgtype)
            handler = {"/scan": adapter.on_scan, "/odom": adapter.on_odom,
                       "/goal_pose": adapter.on_goal}.get(c.topic)
            if handler:
                handler(msg)
                pending[c.topic] = True
        states.append(adapter.state())
        commands.append(adapter.command())
    assert np.array_equal(np.array(states), want_states)
    assert ep.cause[-1] == 3 and not adapter.goal_reached()  # the policy drives every frame
    for s, cmd in zip(states, commands, strict=True):
        want = action_to_command(reference.act({"state": s[None]})[0], real.sim_config())
        assert cmd == want
    adapter.set_goal(*ep.final_pose[:2])
    assert adapter.goal_reached() and adapter.command() == (0.0, 0.0)


def test_node_script_parses_its_options_without_ros():
    import importlib.util

    path = Path(__file__).resolve().parents[2] / "scripts" / "ros2_policy_node.py"
    spec = importlib.util.spec_from_file_location("ros2_policy_node", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # importable: rclpy is imported only in main()
    args = mod.parse_args(["--weights", "a.safetensors", "--period", "0.25", "--scan-flipped"])
    assert args.period == 0.25 and args.scan_flipped and args.cmd == "/cmd_vel"


def test_real_dataset_round_trip(tmp_path):
    """A real (imported) episode exports and imports back to the same frames."""
    from ros_bags import write_synthetic

    bag = write_synthetic(tmp_path / "b.bag", "ros1", odom_hz=7.0, goals=[(0.0, 5, 5)])
    first = load(import_bags([bag], tmp_path / "real"))
    again = load(import_bags([export_bag(tmp_path / "real", 0, tmp_path / "ep0")],
                             tmp_path / "again"))
    a, b = first.episode(0), again.episode(0)
    assert np.array_equal(a.state, b.state) and np.array_equal(a.scan, b.scan)
    np.testing.assert_allclose(b.action, a.action, rtol=0, atol=np.finfo(np.float32).eps)
    np.testing.assert_allclose(b.pose, a.pose, atol=1e-12)


def test_adapter_refuses_a_goal_in_another_frame():
    from types import SimpleNamespace as NS

    class Zero:
        def act(self, obs):
            return np.zeros((1, 2), np.float32)

    adapter = PolicyAdapter(Zero())
    pose = NS(position=NS(x=1.0, y=2.0), orientation=NS(x=0.0, y=0.0, z=0.0, w=1.0))
    goal = NS(header=NS(frame_id="map"), pose=pose)
    adapter.on_goal(goal)  # before any odometry: the frame is checked when both are known
    assert adapter.command() is None
    adapter.on_odom(NS(header=NS(frame_id="odom"), pose=NS(pose=pose),
                       twist=NS(twist=NS(linear=NS(x=0.0), angular=NS(z=0.0)))))
    adapter.on_scan(NS(ranges=np.ones(360, np.float32), angle_min=0.0,
                       angle_max=359 * np.pi / 180, angle_increment=np.pi / 180,
                       range_min=0.1, range_max=3.5))
    with pytest.raises(ValueError, match="goal in frame 'map'"):
        adapter.command()
    adapter.set_goal(3.0, 2.0)
    assert adapter.command() == (0.11, 0.0)  # a = (0, 0): half speed, straight
