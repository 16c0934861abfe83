"""Builds on a Dask cluster (``RFVOL_DASK_SCHEDULER``): a real ``LocalCluster`` of two worker processes, never a mock."""

from __future__ import annotations

from pathlib import Path

import pytest
from distributed import Client, LocalCluster
from fastapi.testclient import TestClient
from service_helpers import SLOT_QUERY, SLOT_SPEC, make_settings

from rfvol.errors import InvalidParameterError
from service.app import create_app


def _plan(client: TestClient) -> dict[str, object]:
    created = client.post("/scenes", json=SLOT_SPEC)
    assert created.status_code == 201, created.text
    assert created.json()["status"] == "ready"
    planned = client.post(f"/scenes/{created.json()['id']}/plans", json=SLOT_QUERY)
    assert planned.status_code == 201, planned.text
    return dict(planned.json())


def test_scene_builds_run_on_the_cluster_and_plan_as_they_do_here(tmp_path: Path) -> None:
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        settings = make_settings(tmp_path / "dask", dask_scheduler=cluster.scheduler_address)
        with TestClient(create_app(settings)) as client:
            remote = _plan(client)
        with Client(cluster) as probe:
            ran = probe.run_on_scheduler(lambda dask_scheduler: sorted(dask_scheduler.task_prefixes))
        assert {"block_values", "centre_values"} <= set(ran)  # the workers computed the blocks and centres
    with TestClient(create_app(make_settings(tmp_path / "here"))) as client:
        here = _plan(client)
    assert remote["path"] == here["path"] and remote["length"] == here["length"]


def test_an_unreachable_scheduler_stops_the_start_and_names_the_setting(tmp_path: Path) -> None:
    settings = make_settings(tmp_path, dask_scheduler="tcp://127.0.0.1:9")
    with pytest.raises(InvalidParameterError, match=r"RFVOL_DASK_SCHEDULER 'tcp://127\.0\.0\.1:9': no Dask scheduler"):
        with TestClient(create_app(settings)):
            pass
