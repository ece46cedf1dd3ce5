"""Noise schedules: they reach noise, decrease monotonically; the forward process is standard."""

import pytest
import torch

from s2hgrasp.diffusion.schedule import make_schedule


@pytest.mark.parametrize("kind", ["cosine", "linear"])
def test_schedule_reaches_noise(kind):
    s = make_schedule(kind, 1000)
    a = s.alphas_cumprod
    assert a.shape == (1000,)
    assert float(a[-1]) < 1e-2, "sampling starts from N(0, I), so alpha_bar_T must be ~0"
    assert float(a[0]) > 0.99
    assert bool((a[1:] < a[:-1]).all())
    assert bool(((s.betas > 0) & (s.betas <= 0.999)).all())


def test_linear_matches_ddpm_definition():
    s = make_schedule("linear", 1000)
    assert float(s.betas[0]) == pytest.approx(1e-4)
    assert float(s.betas[-1]) == pytest.approx(0.02)
    assert float(s.alphas_cumprod[10]) == pytest.approx(float(torch.prod(1 - s.betas[:11])))


def test_add_noise_is_the_standard_forward_process():
    s = make_schedule("cosine", 100)
    x0 = torch.full((3, 61), 2.0)
    eps = torch.ones(3, 61)
    t = torch.tensor([0, 50, 99])
    xt = s.add_noise(x0, eps, t)
    a = s.alphas_cumprod[t].float()[:, None]
    torch.testing.assert_close(xt, (a.sqrt() * 2 + (1 - a).sqrt()).expand(3, 61))
    # t = 0 is nearly clean (the paper's swapped formula would make it nearly pure noise).
    assert (xt[0] - 2).abs().max() < 0.1
    with pytest.raises(ValueError, match="timesteps"):
        s.add_noise(x0, eps, torch.tensor([0, 1, 100]))
    with pytest.raises(ValueError, match="unknown schedule"):
        make_schedule("quadratic", 10)
