"""The campaign's tasks on a Dask LocalCluster (loopback, 2 worker processes): what --scheduler uses."""
from __future__ import annotations

from dataclasses import replace

import pytest

pytestmark = pytest.mark.slow


def test_campaign_on_a_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    from elm_footstep.trainer import finished_cases, load_preset, make_executor, run_campaign

    tiny = load_preset("tiny")
    preset = replace(tiny, name="dask-test", n_cases=2, wave_size=1, max_evals=3, popsize=2,
                     protocol=replace(tiny.protocol, duration_s=0.5), opt_duration_s=0.3)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        executor, close = make_executor(0, cluster.scheduler_address)  # the --scheduler path
        try:
            summary = run_campaign(tmp_path, preset, seed=5, executor=executor)
        finally:
            close()
    assert summary.solved_now == 2 and summary.resumed == 0
    done = finished_cases(tmp_path)
    assert sorted(done) == [0, 1]
    first, second = sorted(done.values(), key=lambda r: abs(complex(r.ix_kgmps, r.iy_kgmps)))
    assert not first.warm and second.warm  # the second wave started from the first's solution
    assert all((tmp_path / "bags" / f"case_{i:05d}" / "metadata.yaml").is_file() for i in range(2))
