"""The ROS tests need the navdata[ros] extra (rosbags); their bags are written by rosbags
itself (`ros_bags`)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

pytest.importorskip("rosbags")
sys.path.insert(0, str(Path(__file__).resolve().parent))
