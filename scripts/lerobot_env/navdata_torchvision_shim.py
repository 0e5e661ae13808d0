"""Let the registry's CUDA torchvision wheel import beside the CPU torch 2.13.0.

Installed into ``.venv-lerobot`` by ``scripts/lerobot_env.sh`` together with
``navdata_torchvision_shim.pth``, which runs ``install()`` at interpreter start-up.
``install()`` only adds a meta-path finder: nothing is imported until something imports
``torchvision`` (lerobot does at module level). Then, just before torchvision loads, the
two operator schemas its CUDA build expects (``torchvision::nms``, ``torchvision::qnms``)
are defined, so ``import torchvision``, ``from lerobot.datasets.lerobot_dataset import
LeRobotDataset`` and ``lerobot-dataset-viz`` work. If the schemas already exist (a CPU
torchvision build, or someone defined them) nothing is changed.
"""

from __future__ import annotations

import sys
from importlib.abc import MetaPathFinder

_LIBRARY = []  # keeps the torch.library.Library object alive


def _define_schemas() -> None:
    import torch

    try:
        torch.ops.torchvision.nms.default  # noqa: B018  (raises if the schema is missing)
        return  # a CPU torchvision build, or someone defined them already
    except (AttributeError, RuntimeError):
        pass
    lib = torch.library.Library("torchvision", "DEF")
    lib.define("nms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
    lib.define("qnms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
    _LIBRARY.append(lib)


class _TorchvisionShim(MetaPathFinder):
    def find_spec(self, name, path=None, target=None):  # noqa: ANN001
        if name == "torchvision":
            sys.meta_path.remove(self)
            _define_schemas()
        return None  # let the normal finders load the real module


def install() -> None:
    if not any(isinstance(f, _TorchvisionShim) for f in sys.meta_path):
        sys.meta_path.insert(0, _TorchvisionShim())
