"""The learner's tests need the `train` extra (torch, safetensors); skip them without it.

`baselines/` is not an installed package: put the repository root on the path so the
tests import it however pytest is started."""

import importlib.util
import sys
from pathlib import Path

ROOT = str(Path(__file__).resolve().parents[2])
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

collect_ignore_glob = [] if importlib.util.find_spec("torch") else ["test_nets.py",
                                                                    "test_train.py"]
