"""LaserScan resampling: any geometry -> 360 beams CCW from the heading, ranges mapped as
the simulator reports them, the 36 state sectors pooled as the simulator pools them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navdata.ros.scan import ScanGeometry, ScanGeometryError, check_geometry, resample
from navdata.sim.config import LidarConfig
from navdata.sim.core import build_state

LID = LidarConfig()
STEP = 2 * math.pi / LID.beams


def f(angle):
    return 2.0 + 1.5 * np.cos(angle) + 0.3 * np.sin(3 * angle)


def test_360_beams_from_zero_map_one_to_one():
    g = ScanGeometry(360, 0.0, STEP)
    r = f(np.arange(360) * STEP).astype(np.float32)
    assert np.array_equal(resample(g, r, 0.05, 10.0, LID), r)


def test_reversed_direction_gives_the_same_scan():
    """A clockwise scan (negative increment, angle_max < angle_min) of the same scene."""
    ang = -np.arange(360) * STEP  # 0, -1°, -2°, ...
    g = ScanGeometry(360, 0.0, -STEP)
    out = resample(g, f(ang).astype(np.float32), 0.05, 10.0, LID)
    want = f(np.arange(360) * STEP).astype(np.float32)
    np.testing.assert_allclose(out, want, atol=1e-6)


def test_ros_style_minus_pi_start_and_mount_offset():
    """angle_min = -π (many drivers) and a laser mounted turned by 90°."""
    n = 360
    ang = -math.pi + np.arange(n) * STEP
    robot = ang + math.pi / 2
    g = ScanGeometry(n, -math.pi, STEP, offset=math.pi / 2)
    out = resample(g, f(robot).astype(np.float32), 0.05, 10.0, LID)
    np.testing.assert_allclose(out, f(np.arange(360) * STEP), atol=1e-5)


def test_flipped_laser_mirrors():
    g = ScanGeometry(360, 0.0, STEP, flipped=True)
    r = f(-np.arange(360) * STEP).astype(np.float32)  # beam i sees robot angle -i°
    np.testing.assert_allclose(resample(g, r, 0.05, 10.0, LID), f(np.arange(360) * STEP),
                               atol=1e-5)


@pytest.mark.parametrize("beams", [720, 1440, 1000])
def test_denser_scan_takes_the_nearest_return_in_each_bin(beams):
    inc = 2 * math.pi / beams
    ang = np.arange(beams) * inc
    r = f(ang).astype(np.float32)
    out = resample(ScanGeometry(beams, 0.0, inc), r, 0.05, 10.0, LID)
    bins = np.floor(ang / STEP + 0.5).astype(int) % 360
    want = np.full(360, np.inf)
    np.minimum.at(want, bins, r.astype(np.float64))
    np.testing.assert_array_equal(out, want.astype(np.float32))


def test_sparser_scan_fills_each_bin_from_the_nearest_beam():
    beams = 228  # e.g. a 1.58° lidar
    inc = 2 * math.pi / beams
    out = resample(ScanGeometry(beams, 0.0, inc), f(np.arange(beams) * inc).astype(np.float32),
                   0.05, 10.0, LID)
    # within half a beam spacing of the true function (slope <= 1.5 + 0.9 m/rad)
    assert np.abs(out - f(np.arange(360) * STEP)).max() <= 2.4 * inc / 2 + 1e-6


def test_partial_field_of_view_reads_no_return_outside():
    """A 180° front scan (-90°..+90°): the rear bins read range_max."""
    n = 181
    g = ScanGeometry(n, -math.pi / 2, STEP)
    ang = -math.pi / 2 + np.arange(n) * STEP
    out = resample(g, f(ang).astype(np.float32), 0.05, 10.0, LID)
    deg = np.arange(360)
    front = (deg <= 90) | (deg >= 270)
    np.testing.assert_allclose(out[front], f(deg[front] * STEP), atol=1e-5)
    assert (out[~front] == np.float32(LID.range_max)).all()


def test_invalid_readings_map_as_the_simulator_reports():
    g = ScanGeometry(360, 0.0, STEP)
    r = np.full(360, 1.0, np.float32)
    r[:8] = [np.inf, np.nan, 0.0, 5.0, -np.inf, 0.08, 0.02, 9.0]  # msg limits 0.12 .. 3.5
    out = resample(g, r, 0.12, 3.5, LID)
    hi, lo = np.float32(LID.range_max), np.float32(LID.range_min)
    assert out[:8].tolist() == [hi, hi, hi, hi, lo, lo, lo, hi]
    assert (out[8:] == 1.0).all()
    # a valid reading beyond the dataset's range_max is clipped to it
    r2 = np.full(360, 8.0, np.float32)
    assert (resample(g, r2, 0.1, 12.0, LID) == hi).all()


def test_state_sectors_are_the_simulators_pooling():
    g = ScanGeometry(720, 0.0, STEP / 2)
    rng = np.random.default_rng(0)
    scan = resample(g, rng.uniform(0.2, 3.0, (4, 720)).astype(np.float32), 0.1, 3.5, LID)
    state = build_state(scan, np.zeros((4, 3)), np.ones((4, 2)), np.zeros((4, 2)), 36)
    # sector j = beams [10j - 5, 10j + 5) of the resampled scan
    want = np.roll(scan, 5, axis=1).reshape(4, 36, 10).min(axis=2)
    assert np.array_equal(state[:, :36], want)


@pytest.mark.parametrize("n,a0,a1,inc,why", [
    (0, 0.0, 1.0, 0.1, "zero beams"),
    (10, 0.0, 0.9, -0.1, "negative angle_increment"),
    (10, 0.0, 0.9, 0.0, "angle_increment 0"),
])
def test_bad_geometry(n, a0, a1, inc, why):
    with pytest.raises(ScanGeometryError, match=why):
        check_geometry(n, a0, a1, inc)
