"""A/B of the TD3 update: the working tree's `baselines/` against a git revision's, in one process.

    .venv/bin/python benchmarks/train_ab.py [--base HEAD] [--seconds 40] [--precision fp32]

How a candidate change to the update is judged before it is kept (docs/bench/train.md):
make the change in the working tree, then run this. Both versions of `baselines/` (the
revision's via ``git archive``) are loaded side by side, each builds the reference agent
on the same synthetic transitions as `train_throughput.py`, and their updates alternate
with the plain loop in blocks of 10 (`train_throughput.interleaved`), so all three see
the same load. Run it once with no change to read the order bias (the same code against
itself). The last line is JSON: updates/s of each, ``new_over_base`` and both over plain.
"""

from __future__ import annotations

import argparse
import io
import json
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402
import torch  # noqa: E402
from train_throughput import B, PlainTD3, S, interleaved, synthetic  # noqa: E402


def _load_baselines(root: Path):
    """`baselines.td3` and `baselines.loop` imported from `root` (a fresh module set)."""
    for k in [k for k in sys.modules if k == "baselines" or k.startswith("baselines.")]:
        del sys.modules[k]
    sys.path.insert(0, str(root))
    try:
        import baselines.loop as loop
        import baselines.td3 as td3
    finally:
        sys.path.remove(str(root))
    return td3, loop


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", default="HEAD", help="git revision to compare against")
    ap.add_argument("--seconds", type=float, default=40.0, help="interleaved time in all [s]")
    ap.add_argument("--precision", default="fp32", choices=("fp32", "bf16"),
                    help="both agents' --precision (a revision before bf16 takes fp32 only)")
    args = ap.parse_args()
    kw = {} if args.precision == "fp32" else {"precision": args.precision}
    torch.set_num_threads(1)
    data = synthetic(200_000)
    agents = {}
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.base, "baselines"],
                                 check=True, capture_output=True).stdout
        with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
            tar.extractall(tmp, filter="data")
        for name, root in (("base", Path(tmp)), ("new", ROOT)):
            td3, loop = _load_baselines(root)
            torch.manual_seed(0)
            agent = td3.TD3("td3", td3.Args(), S, actor_lr=3e-4, critic_lr=3e-4, gamma=0.99,
                            tau=0.005, **kw)
            sample = loop.offline_sampler(data, B, np.random.default_rng(0))
            agents[name] = (agent, sample)
    plain = PlainTD3(data)
    fns = {name: (lambda a=a, s=s: a.update(s())) for name, (a, s) in agents.items()}
    fns["plain"] = plain.update
    rates = interleaved(fns, args.seconds)
    out = {**{k: round(v, 1) for k, v in rates.items()}, "base_rev": args.base,
           "precision": args.precision,
           "new_over_base": round(rates["new"] / rates["base"], 3),
           "new_over_plain": round(rates["new"] / rates["plain"], 3),
           "base_over_plain": round(rates["base"] / rates["plain"], 3)}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
