"""The learner's tests need the `train` extra (torch, safetensors); skip them without it."""

import importlib.util

collect_ignore_glob = [] if importlib.util.find_spec("torch") else ["test_nets.py",
                                                                    "test_train.py"]
