"""The grid part of the model benchmark times the guidance energy's nearest-point query against
its former ranking: both must answer the same queries with points at the same distance."""

from __future__ import annotations

import torch

from s2hgrasp.geometry import knn


def test_former_and_current_ranking_pick_equally_near_points(bench_model):
    gen = torch.Generator().manual_seed(3)
    pts = torch.rand(2, 500, 3, generator=gen) * 0.1
    query = pts[:, :300] + 0.01 * torch.randn(2, 300, 3, generator=gen)
    grid = knn.build_point_grid(pts, padding=0.03, size=8, candidates=16)
    rows = grid.candidate_points.transpose(1, 2).contiguous()  # the former (c, 4) layout
    former = bench_model._ref_grid_rank(grid, rows, query)
    current = knn.grid_nearest(grid, query, pts)
    d_former = (knn.gather_points(pts, former) - query).norm(dim=-1)
    d_current = (knn.gather_points(pts, current) - query).norm(dim=-1)
    torch.testing.assert_close(d_current, d_former, rtol=0, atol=1e-6)
    # Both are the nearest of the cell's candidates: brute force over those candidates.
    G = grid.size
    ijk = ((query - grid.lo[:, None]) / grid.cell[:, None, None]).floor().clamp(0, G - 1).long()
    flat = (ijk[..., 0] * G + ijk[..., 1]) * G + ijk[..., 2]
    cands = torch.gather(grid.candidates.long(), 1, flat[..., None].expand(-1, -1, 16))
    d_all = knn.gather_points(pts, cands.view(2, -1)).view(2, 300, 16, 3) - query[:, :, None]
    torch.testing.assert_close(d_current, d_all.norm(dim=-1).amin(-1), rtol=0, atol=1e-6)


def test_grid_rows_report_both_rankings(bench_model):
    rows = bench_model.grid_rows(device=torch.device("cpu"), repeats=1, hands=2)
    assert [("former" in r.name, "current" in r.name) for r in rows] == [
        (True, False),
        (False, True),
    ]
    assert all(r.seconds > 0 and r.rate > 0 for r in rows)
    # The same share of queries miss their nearest point under either ranking.
    shares = [float(r.name.rsplit("; ", 1)[1].split("%")[0]) for r in rows]
    assert abs(shares[0] - shares[1]) <= 0.5
