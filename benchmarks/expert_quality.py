"""Expert quality: success / collision / timeout rates and SPL (95% CI) per world family.

World seeds are the first N seeds of the train split (printed), one task per world from
`sample_tasks(world, 1, seed)` with default arguments; SimConfig defaults (500-step limit).
SPL uses `shortest_path_length` (shortest collision-free path for the robot's radius).

    .venv/bin/python benchmarks/expert_quality.py [--tasks 200] [--n-envs 64]

Last line: JSON {"tasks_per_family": N, "families": {family: {"success": ..., ...}}}.
"""

from __future__ import annotations

import argparse
import json
import time

from navdata.experts.astar import shortest_path_length
from navdata.experts.rollout import family_episodes, run_episodes, summarize
from navdata.worlds import FAMILIES, SEED_SPLITS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", type=int, default=200, help="tasks (worlds) per family")
    ap.add_argument("--n-envs", type=int, default=64, help="batch size")
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--first-seed", type=int, default=SEED_SPLITS["train"][0],
                    help="first world seed (default: start of the train split)")
    args = ap.parse_args()
    lo = args.first_seed
    print(f"world seeds {lo}..{lo + args.tasks - 1}, task seed = world seed, "
          f"sample_tasks defaults")
    fams = {}
    print(f"{'family':>9} {'success':>8} {'collision':>9} {'timeout':>8} {'SPL':>6} "
          f"{'SPL 95% CI':>15} {'steps':>6} {'max':>4} {'fails':>s}")
    for fam in args.families.split(","):
        t0 = time.perf_counter()
        eps = family_episodes(fam, args.tasks, first_seed=lo)
        outs = run_episodes(eps, n_envs=args.n_envs)
        shortest = [shortest_path_length(e.world, e.start[:2], e.goal[:2]) for e in eps]
        q = summarize(outs, shortest)
        fails = [f"{lo + k}:{o.cause_name}" for k, o in enumerate(outs) if o.cause != 1]
        print(f"{fam:>9} {q.success:>8.3f} {q.collision:>9.3f} {q.timeout:>8.3f} {q.spl:>6.3f} "
              f"  [{q.spl_ci95[0]:.3f}, {q.spl_ci95[1]:.3f}] {q.mean_steps:>6.1f} {q.max_steps:>4} "
              f"{' '.join(fails) or '-'}  ({time.perf_counter() - t0:.0f} s)")
        fams[fam] = {k: v for k, v in q.to_dict().items() if k != "n"}
    print(json.dumps({"tasks_per_family": args.tasks, "families": fams}))


if __name__ == "__main__":
    main()
