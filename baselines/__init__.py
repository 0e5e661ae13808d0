"""The reference learner: offline pre-training and online fine-tuning on navdata.

Consumes navdata's public API only (datasets, the batched simulator, the eval
harness); nothing in `navdata` imports it. Entry point: ``python -m baselines.train``.

- `baselines.nets`: the reference actor and the batched twin critics;
- `baselines.buffer`: prioritized replay with permanent expert transitions;
- `baselines.td3` (TD3, DDPG, TD3+BC) and `baselines.sac`: one file per family;
- `baselines.train` and `baselines.loop`: the one loop, offline then online;
- `baselines.io`: datasets, checkpoints, `--help` from dataclass docstrings;
- `baselines.report`: results JSON, BASELINES.md and plots from runs.
"""
