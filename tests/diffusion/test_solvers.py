"""make_sampler: the diffusers-backed DDIM against the hand-written reference, DPM-Solver++
against a hand-written 2M update and closed-form denoisers."""

import math

import pytest
import torch
from ddim_reference import DDIMSampler
from diffusers import DDIMScheduler

from s2hgrasp.diffusion.schedule import make_schedule
from s2hgrasp.diffusion.solvers import make_sampler, trailing_timesteps


@pytest.mark.parametrize("steps", [7, 10, 50])
@pytest.mark.parametrize("eta", [0.0, 0.5, 1.0])
def test_ddim_matches_reference_step_for_step(steps, eta):
    """Same states, same x0 predictor, same noise: identical trajectories (7 does not divide
    T = 1000, where diffusers' own ``t − T // n`` would step to the wrong timestep)."""
    schedule = make_schedule("cosine", 1000)
    ours = make_sampler("ddim", schedule, clip_sample=1.5)
    ref = DDIMSampler(schedule, clip_sample=1.5)
    assert ours.set_timesteps(steps).tolist() == ref.set_timesteps(steps).tolist()
    g = torch.Generator().manual_seed(0)
    x = torch.randn(4, 61, generator=g, dtype=torch.float64)
    x_ref = x.clone()
    g_ours, g_ref = torch.Generator().manual_seed(5), torch.Generator().manual_seed(5)
    for i, t in enumerate(ours.timesteps.tolist()):
        x0, x0_ref = 2.0 * torch.tanh(x), 2.0 * torch.tanh(x_ref)  # exceeds the clamp
        if i % 2:  # explicit noise on odd steps, the generator on even ones
            z = torch.randn(4, 61, generator=g, dtype=torch.float64)
            out = ours.step(x0, t, x, eta=eta, variance_noise=z)
            out_ref = ref.step(x0_ref, t, x_ref, eta=eta, variance_noise=z)
        else:
            out = ours.step(x0, t, x, eta=eta, generator=g_ours)
            out_ref = ref.step(x0_ref, t, x_ref, eta=eta, generator=g_ref)
        torch.testing.assert_close(out.pred_original_sample, out_ref.pred_original_sample)
        x, x_ref = out.prev_sample, out_ref.prev_sample
        torch.testing.assert_close(x, x_ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("steps", [1, 3, 7, 10, 20, 50, 1000])
def test_trailing_timesteps(steps):
    """Descending, first T − 1, and diffusers' own "trailing" timesteps for the same n."""
    sampler = make_sampler("dpmsolver++", make_schedule("cosine", 1000))
    ts = sampler.set_timesteps(steps)
    assert ts.dtype == torch.long and ts.tolist() == sampler.timesteps.tolist()
    assert len(ts) == steps and int(ts[0]) == 999 and bool((ts[:-1] > ts[1:]).all())
    ref = DDIMScheduler(num_train_timesteps=1000, timestep_spacing="trailing")
    ref.set_timesteps(steps)
    assert ts.tolist() == ref.timesteps.tolist() == trailing_timesteps(1000, steps).tolist()
    assert make_sampler("ddim", make_schedule("linear", 1000)).set_timesteps(steps).tolist() == (
        ts.tolist()
    )


@pytest.mark.parametrize("kind", ["ddim", "dpmsolver++"])
@pytest.mark.parametrize("steps", [7, 10])
def test_final_sample_is_last_x0(kind, steps):
    schedule = make_schedule("cosine", 1000)
    sampler = make_sampler(kind, schedule)
    sampler.set_timesteps(steps)
    x = torch.randn(3, 61, generator=torch.Generator().manual_seed(4))
    for t in sampler.timesteps.tolist():
        out = sampler.step(torch.sin(3 * x), t, x)
        x = out.prev_sample
    torch.testing.assert_close(x, out.pred_original_sample, rtol=0, atol=1e-6)


@pytest.mark.parametrize("kind", ["ddim", "dpmsolver++"])
def test_point_mass_data_gives_that_point(kind):
    """Data = one point mu: the exact x0 denoiser is mu; 10 steps land on mu."""
    sampler = make_sampler(kind, make_schedule("cosine", 1000))
    sampler.set_timesteps(10)
    mu = torch.linspace(-1, 1, 61)[None].expand(8, 61)
    x = torch.randn(8, 61, generator=torch.Generator().manual_seed(1))
    for t in sampler.timesteps.tolist():
        x = sampler.step(mu, t, x).prev_sample
        assert torch.isfinite(x).all()
    torch.testing.assert_close(x, mu, rtol=0, atol=1e-6)


def _gaussian_x0(x, t, schedule, mu, s2):
    """E[x0 | x_t] for data x0 ~ N(mu, s2 I)."""
    a = float(schedule.alphas_cumprod[t])
    return mu + (a**0.5) * s2 / (a * s2 + 1 - a) * (x - a**0.5 * mu)


def _solve(kind, schedule, steps, xT, mu, s2):
    sampler = make_sampler(kind, schedule)
    ts = sampler.set_timesteps(steps).tolist()
    x = xT.clone()
    for t in ts:
        x = sampler.step(_gaussian_x0(x, t, schedule, mu, s2), t, x).prev_sample
    return x, ts


def test_dpmsolver_gaussian_data_follows_the_ode():
    """Data N(mu, s²), exact denoiser: the probability-flow ODE maps x_T to
    mu + s / sqrt(ā_T s² + 1 − ā_T) · (x_T − sqrt(ā_T) mu). DPM-Solver++(2M) is second order:
    at 10 steps it is several times closer than DDIM, and its error falls ≥ 8× from 10 to 20."""
    schedule = make_schedule("cosine", 1000)
    mu, s2 = 0.3, 0.25
    xT = torch.randn(2000, 4, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    err = {}
    for kind in ("ddim", "dpmsolver++"):
        for steps in (10, 20):
            x, ts = _solve(kind, schedule, steps, xT, mu, s2)
            a_T = float(schedule.alphas_cumprod[ts[0]])
            exact = mu + s2**0.5 / (a_T * s2 + 1 - a_T) ** 0.5 * (xT - a_T**0.5 * mu)
            err[kind, steps] = float((x - exact).abs().max() / (exact - mu).abs().max())
    assert err["dpmsolver++", 10] < 0.4 * err["ddim", 10]
    assert err["dpmsolver++", 20] < err["dpmsolver++", 10] / 8
    assert err["dpmsolver++", 20] < 0.01
    assert err["ddim", 20] == pytest.approx(err["ddim", 10] / 2, rel=0.2)  # first order


def test_dpmsolver_matches_hand_written_2m():
    """DPM-Solver++(2M) of Lu et al. (2022), Alg. 2, data prediction, VP (α_t = sqrt(ā_t),
    σ_t = sqrt(1 − ā_t), λ = log α/σ): first step and last step (to σ = 0) first order,
    D = (1 + 1/(2r)) x0_i − 1/(2r) x0_{i−1}, x' = (σ'/σ) x − α' (e^{−h} − 1) D, r = h_prev/h.
    The x0 predictor is an arbitrary function, as a guided one would be."""
    schedule = make_schedule("linear", 1000)
    sampler = make_sampler("dpmsolver++", schedule)
    ts = sampler.set_timesteps(8).tolist()
    ac = schedule.alphas_cumprod
    alpha = [float(ac[t]) ** 0.5 for t in ts] + [1.0]
    sigma = [float(1 - ac[t]) ** 0.5 for t in ts] + [0.0]
    lam = [math.log(a / s) if s > 0 else math.inf for a, s in zip(alpha, sigma, strict=True)]
    x = torch.randn(5, 61, generator=torch.Generator().manual_seed(2), dtype=torch.float64)
    y = x.clone()
    x0_prev = None
    for i, t in enumerate(ts):
        x = sampler.step(torch.tanh(2 * x) + 0.1 * i, t, x).prev_sample
        x0 = torch.tanh(2 * y) + 0.1 * i
        h = lam[i + 1] - lam[i]
        if i == 0 or i == len(ts) - 1:
            D = x0
        else:
            r = (lam[i] - lam[i - 1]) / h
            D = (1 + 1 / (2 * r)) * x0 - 1 / (2 * r) * x0_prev
        y = sigma[i + 1] / sigma[i] * y - alpha[i + 1] * (math.exp(-h) - 1) * D
        x0_prev = x0
        torch.testing.assert_close(x, y, rtol=1e-5, atol=1e-5)


def test_dpmsolver_is_stateful_and_deterministic():
    schedule = make_schedule("cosine", 1000)
    sampler = make_sampler("dpmsolver++", schedule, clip_sample=1.0)
    ts = sampler.set_timesteps(5).tolist()
    x = torch.zeros(2, 3)
    with pytest.raises(ValueError, match="expected timestep 999"):
        sampler.step(x, ts[1], x)
    with pytest.raises(ValueError, match="eta must be 0"):
        sampler.step(x, ts[0], x, eta=0.5)
    out = sampler.step(torch.full((2, 3), 4.0), ts[0], x)
    assert float(out.pred_original_sample.max()) == 1.0
    for t in ts[1:]:
        sampler.step(x, t, x)
    with pytest.raises(ValueError, match="run finished"):
        sampler.step(x, ts[-1], x)
    sampler.set_timesteps(5)  # a new run
    sampler.step(x, ts[0], x)


def test_errors():
    with pytest.raises(ValueError, match="unknown sampler kind"):
        make_sampler("euler", make_schedule("cosine", 100))
    sampler = make_sampler("ddim", make_schedule("cosine", 100))
    with pytest.raises(ValueError, match="num_inference_steps"):
        sampler.set_timesteps(101)
