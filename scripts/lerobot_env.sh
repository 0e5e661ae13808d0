#!/usr/bin/env bash
# Build .venv-lerobot: a separate environment holding the real lerobot 0.4.4 reader (and
# Rerun, Hugging Face `datasets`) that navdata's peer tests and benchmark run in.
#
# lerobot 0.4.4 is the newest release for Python 3.11 and pins torch<2.11, whose plain
# install pulls a multi-GB CUDA build; so (see shared ENVIRONMENT.md) we install the CPU
# torch==2.13.0 first, lerobot with --no-deps, then its needed extras pinned by hand, with
# numpy<2.4 (numpy 2.4 breaks lerobot 0.4.4's save_episode for shape-(1,) features).
# Idempotent: a marker file records a finished build; delete .venv-lerobot to rebuild.
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PY:-python3}"
VENV=.venv-lerobot
MARKER="$VENV/.navdata-lerobot-env-v1"

# The torchvision operator shim (scripts/lerobot_env/navdata_torchvision_shim.py): a .pth
# file registers it at start-up, so lerobot's own tools (LeRobotDataset, lerobot-dataset-viz)
# import in this environment with no hand-typed workaround. Cheap, so always (re)installed.
install_shim() {
    local site
    site=$("$VENV/bin/python" -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
    cp scripts/lerobot_env/navdata_torchvision_shim.py "$site/"
    echo "import navdata_torchvision_shim; navdata_torchvision_shim.install()" \
        > "$site/navdata_torchvision_shim.pth"
}

if [ -f "$MARKER" ]; then
    install_shim
    echo "lerobot env: $VENV already built ($MARKER)"
    exit 0
fi
test -x "$VENV/bin/python" || "$PY" -m venv "$VENV"
PIP="$VENV/bin/python -m pip"
export PIP_DISABLE_PIP_VERSION_CHECK=1
$PIP install -q torch==2.13.0
$PIP install -q --no-deps lerobot==0.4.4
$PIP install -q "numpy<2.4" "datasets>=4,<5" "huggingface-hub>=0.34.2,<0.36" \
    torchvision==0.28.0 "av>=15,<16" draccus==0.10.0 jsonlines \
    "accelerate>=1.10,<2" "packaging>=24.2,<26"
# Rerun's own LeRobot v3 reader (rerun.experimental.LeRobotReader).
$PIP install -q "rerun-sdk>=0.41,<0.42" "numpy<2.4"
# navdata itself without touching the pinned stack; then its light runtime deps.
$PIP install -q "numba>=0.59" "pyarrow>=14" "gymnasium>=1.0" "tqdm>=4.60" "numpy<2.4"
$PIP install -q --no-deps -e .
install_shim
"$VENV/bin/python" - <<'PY'
import torch
import torchvision  # noqa: F401  (works through the shim)
import lerobot.datasets.lerobot_dataset  # noqa: F401
import datasets, pyarrow, rerun  # noqa: F401,E401
print("lerobot env ok: torch", torch.__version__, "rerun", rerun.__version__)
PY
touch "$MARKER"
echo "lerobot env: built $VENV"
