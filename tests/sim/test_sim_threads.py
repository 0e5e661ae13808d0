"""numba's threading layer is chosen by entry points, never on import, and generation,
evaluation and replay run the expert on executors whose workers have several threads
(`navdata.sim.threads`). Each check runs in a fresh interpreter: the layer is per process
and fixed by the first parallel kernel."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _run(code: str, layer: str | None = None, timeout: float = 600) -> str:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_THREADING_LAYER"}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    if layer is not None:
        env["NUMBA_THREADING_LAYER"] = layer
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env,
                          capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout.strip().splitlines()[-1]


def test_importing_navdata_sets_no_layer_and_entry_points_do():
    out = _run("""
        import numba
        import navdata, navdata.sim.core, navdata.sim.env, navdata.experts.dwa  # noqa
        import navdata.dataset.generate, navdata.eval.harness  # noqa
        before = numba.config.THREADING_LAYER
        import navdata.sim
        from navdata.sim.env import NavEnv
        NavEnv(family="corridor")
        print(before, numba.config.THREADING_LAYER)
    """)
    assert out == "default workqueue"


def test_set_threading_keeps_a_choice_and_refuses_a_change_once_running():
    out = _run("""
        import numpy as np
        from navdata.sim import set_threading
        from navdata.sim.threads import active_layer
        from navdata.sim.lidar import cast_scans
        from navdata.worlds import generate
        first = set_threading()
        cast_scans([generate("corridor", 0)], np.zeros((4, 3)), 36, 0.1, 6.5)
        try:
            set_threading("workqueue")
            refused = "no"
        except RuntimeError:
            refused = "yes"
        print(first, active_layer(), set_threading(), refused)
    """, layer="omp")
    assert out == "omp omp omp yes"


def test_expert_on_threads_and_a_dask_cluster_with_two_threads_per_worker(tmp_path):
    """The workqueue layer (navdata's default) aborts the process when two Python threads
    launch parallel kernels at once; the kernels' lock makes these runs pass, with the
    same results as one worker."""
    pytest.importorskip("distributed")
    out = _run(f"""
        from concurrent.futures import ThreadPoolExecutor
        from pathlib import Path

        import numba
        from distributed import Client, LocalCluster

        from navdata.dataset.generate import generate
        from navdata.dataset.presets import get_preset
        from navdata.dataset.validate import validate
        from navdata.eval.harness import evaluate
        from navdata.eval.standard import SuiteBuildConfig, build_standard_suite

        suite = build_standard_suite("test", SuiteBuildConfig(
            worlds_per_family=1, tasks_per_world=1, time_factor=2.0, min_steps=30,
            max_steps=60))
        tasks = [0, 1, 2, 3]
        one = evaluate("expert", suite, tasks=tasks)
        with ThreadPoolExecutor(2) as ex:
            threads = evaluate("expert", suite, tasks=tasks, workers=2, executor=ex)
        assert one.summary == threads.summary, "threads"
        tmp = Path({str(tmp_path)!r})
        import dataclasses
        from navdata.sim.config import SimConfig
        preset = dataclasses.replace(get_preset("corridor-expert-v1"),
                                     sim=SimConfig(max_steps=30), shard_size=1, batch_envs=2)
        ref = generate(preset, 2, tmp / "ref", progress=False)
        with LocalCluster(n_workers=1, threads_per_worker=2, processes=True, host="127.0.0.1",
                          dashboard_address=None) as cluster, Client(cluster) as client:
            dask = evaluate("expert", suite, tasks=tasks, workers=2, executor=client)
            gen = generate(preset, 2, tmp / "dask", executor="dask",
                           scheduler=cluster.scheduler_address, progress=False)
            bad = validate(gen, replay=True, executor="dask",
                           scheduler=cluster.scheduler_address)
            layers = set(client.run(lambda: numba.threading_layer()).values())
        assert one.summary == dask.summary, "dask"
        assert bad == [], bad
        files = lambda r: {{p.relative_to(r): p.read_bytes() for p in r.rglob("*")
                            if p.is_file()}}
        assert files(ref) == files(gen), "generation bytes"
        print(numba.threading_layer(), sorted(layers))
    """, layer="workqueue")
    assert out == "workqueue ['workqueue']"
