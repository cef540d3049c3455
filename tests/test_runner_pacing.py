"""``--realtime`` paces a stepped rig (sim, stub) to the wall clock, and never a paced one (hardware,
whose ``advance`` already keeps to it): the runner asks ``Rig.paced``, not the backend's name."""

from __future__ import annotations

import dataclasses

import pytest

from app import runner
from app.runner import RunOptions, run_task
from app.task_loader import load_task
from drivers.stub import StubWorld, open_stub_rig
from tests.conftest import TASKS


@pytest.mark.parametrize("paced", [False, True])
def test_realtime_sleeps_only_for_a_rig_that_is_not_paced(paced: bool, monkeypatch) -> None:  # noqa: ANN001
    slept: list[float] = []
    monkeypatch.setattr(runner.time, "sleep", slept.append)  # the stub's time runs ahead: the runner would wait
    rig = dataclasses.replace(open_stub_rig(StubWorld()), paced=paced)
    run_task(load_task(TASKS / "can_850g.yaml"), rig=rig, options=RunOptions(realtime=True, max_time_s=0.2))
    assert bool(slept) is not paced
    assert all(s > 0 for s in slept)
