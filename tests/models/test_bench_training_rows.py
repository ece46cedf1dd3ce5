"""The train part of the model benchmark times both code paths: "before" under the former
searches (``reference_search``), "after" under the current ones with the EMA update."""

from __future__ import annotations

import torch

from s2hgrasp.geometry import knn


def test_training_rows_run_both_paths(monkeypatch, stand_in_hand, make_small_config, bench_model):
    training_rows = bench_model.training_rows
    calls = {"former": 0, "current": 0}
    former, current = knn._former_fps, knn.farthest_point_sample

    def counting_former(*args, **kwargs):
        calls["former"] += 1
        return former(*args, **kwargs)

    def counting_current(*args, **kwargs):
        if not knn._use_reference:
            calls["current"] += 1
        return current(*args, **kwargs)

    monkeypatch.setattr(knn, "_former_fps", counting_former)
    # pointnet2 and the hand encoder import the function by name: count where it is called.
    import s2hgrasp.models.pointnet2 as pointnet2

    monkeypatch.setattr(pointnet2, "farthest_point_sample", counting_current)
    with torch.random.fork_rng():  # the benchmark seeds torch; later tests keep their draws
        rows = training_rows(
            model_cfg=make_small_config(),
            hand=stand_in_hand,
            device=torch.device("cpu"),
            batch_size=2,
            num_points=128,
            num_full=64,
            repeats=1,
            ema_decay=0.9,
        )
    assert [r.name.split(":")[0] for r in rows] == [
        "train step (fwd+bwd+Adam), before",
        "train step (fwd+bwd+Adam), after",
    ]
    assert all(r.seconds > 0 and r.rate == 2 / r.seconds and r.cpu_seconds > 0 for r in rows)
    assert "EMA 0.9" in rows[1].name
    # Warm-up + one round per path, two set abstractions per step.
    assert calls["former"] == 4 and calls["current"] == 4
