"""Look at episodes: Rerun recordings (the ``viz`` extra) and static PNG plots.

- `frames.EpisodeFrames`: what is drawn of one episode, built from a dataset
  (`frames.from_dataset`) or a rollout (`rollout.drive`); no Rerun needed.
- `record.write_episodes`: the .rrd recording / live viewer (needs rerun-sdk,
  ``pip install 'navdata[viz]'``; imported lazily).
- `png.save_episodes_png`: matplotlib pictures of trajectories and scans on the map.
- `expert.ExpertTap` / `expert.record_expert`: the expert's global path and DWA
  candidates; `evalrec.record_eval`: rollouts of an evaluated policy.

See docs/viz.md.
"""

from navdata.viz.frames import EpisodeFrames, from_dataset

__all__ = ["EpisodeFrames", "from_dataset"]
