"""make_sampler("ddim") against plain diffusers' DDIMScheduler and closed-form denoisers."""

import pytest
import torch
from diffusers import DDIMScheduler

from s2hgrasp.diffusion.schedule import make_schedule
from s2hgrasp.diffusion.solvers import make_sampler


def _diffusers_scheduler(schedule):
    sch = DDIMScheduler(
        num_train_timesteps=schedule.num_train_timesteps,
        trained_betas=schedule.betas.numpy(),
        prediction_type="sample",
        timestep_spacing="trailing",
        set_alpha_to_one=True,
        clip_sample=False,
        steps_offset=0,
    )
    sch.alphas_cumprod = schedule.alphas_cumprod.clone()
    return sch


@pytest.mark.parametrize("steps", [10, 50])
@pytest.mark.parametrize("eta", [0.0, 0.5, 1.0])
def test_steps_match_diffusers(steps, eta):
    schedule = make_schedule("cosine", 1000)
    ours = make_sampler("ddim", schedule)
    ref = _diffusers_scheduler(schedule)
    ours.set_timesteps(steps)
    ref.set_timesteps(steps)
    assert ours.timesteps.tolist() == ref.timesteps.tolist()
    assert ours.timesteps[0] == 999
    g = torch.Generator().manual_seed(0)
    x = torch.randn(4, 61, generator=g, dtype=torch.float64)
    x_ref = x.clone()
    for t in ours.timesteps.tolist():
        x0 = torch.tanh(x) * 0.7  # any x0 predictor, applied to each chain's own state
        x0_ref = torch.tanh(x_ref) * 0.7
        z = torch.randn(4, 61, generator=g, dtype=torch.float64)
        x = ours.step(x0, t, x, eta=eta, variance_noise=z).prev_sample
        x_ref = ref.step(x0_ref, t, x_ref, eta=eta, variance_noise=z).prev_sample
        torch.testing.assert_close(x, x_ref, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("eta", [0.0, 1.0])
def test_point_mass_data_gives_that_point(eta):
    """If the data is a single point mu, the exact x0 predictor is mu and DDIM returns mu."""
    sampler = make_sampler("ddim", make_schedule("linear", 1000))
    sampler.set_timesteps(20)
    mu = torch.linspace(-1, 1, 61, dtype=torch.float64)[None].expand(8, 61)
    g = torch.Generator().manual_seed(1)
    x = torch.randn(8, 61, generator=g, dtype=torch.float64)
    for t in sampler.timesteps.tolist():
        x = sampler.step(mu, t, x, eta=eta, generator=g).prev_sample
    torch.testing.assert_close(x, mu, rtol=0, atol=1e-12)


def _gaussian_x0(x, t, schedule, mu, s2):
    """E[x0 | x_t] for data x0 ~ N(mu, s2 I)."""
    a = float(schedule.alphas_cumprod[t])
    var_t = a * s2 + 1 - a
    return mu + (a**0.5) * s2 / var_t * (x - a**0.5 * mu)


# Sample sizes stay under 32768 elements, torch's grain size for intra-op threads: on a busy
# machine the thread hand-offs of larger tensors make these 1000-step loops ten times slower.


def test_eta0_gaussian_data_matches_closed_form_map():
    """With data N(mu, s²) and the exact posterior-mean denoiser, each deterministic DDIM step is
    an affine map x_prev − sqrt(ā')mu = c_t (x_t − sqrt(ā)mu) with
    c_t = (sqrt(ā'ā) s² + sqrt((1−ā')(1−ā))) / (ā s² + 1 − ā), so the output is known exactly per
    sample; with many steps its distribution approaches N(mu, s²)."""
    schedule = make_schedule("cosine", 1000)
    sampler = make_sampler("ddim", schedule)
    mu, s2 = 0.3, 0.25
    g = torch.Generator().manual_seed(2)
    xT = torch.randn(8000, 4, generator=g, dtype=torch.float64)
    gaps = []
    for steps in (10, 100, 1000):
        ts = sampler.set_timesteps(steps).tolist()
        x = xT.clone()
        gain = 1.0
        for i, t in enumerate(ts):
            a = float(schedule.alphas_cumprod[t])
            a_prev = float(schedule.alphas_cumprod[ts[i + 1]]) if i + 1 < len(ts) else 1.0
            gain *= ((a_prev * a) ** 0.5 * s2 + ((1 - a_prev) * (1 - a)) ** 0.5) / (a * s2 + 1 - a)
            x = sampler.step(_gaussian_x0(x, t, schedule, mu, s2), t, x, eta=0.0).prev_sample
        a_T = float(schedule.alphas_cumprod[ts[0]])
        expected = mu + gain * (xT - a_T**0.5 * mu)
        torch.testing.assert_close(x, expected, rtol=1e-10, atol=1e-10)
        assert float(x.mean()) == pytest.approx(mu, abs=0.01)
        assert float(x.var()) == pytest.approx(gain**2 * float(xT.var()), rel=1e-9)
        gaps.append(abs(gain**2 - s2))
    # The discretisation shrinks the variance a little (Cauchy-Schwarz on c_t); the gap closes
    # as the number of steps grows, and the output law tends to the data's N(mu, s²).
    assert gaps[0] > gaps[1] > gaps[2]
    assert gaps[2] < 0.01 * s2


def test_eta1_gaussian_data_moments():
    """η = 1: each step is affine in x_t plus independent noise σ_t z, so the output variance
    follows V' = c_t² V + σ_t² from V = 1, with c_t as above but sqrt(1 − ā' − σ_t²) in place of
    sqrt(1 − ā'); the sampled variance matches it, and it tends to s² with more steps."""
    schedule = make_schedule("cosine", 1000)
    sampler = make_sampler("ddim", schedule)
    mu, s2 = -0.5, 0.09
    g = torch.Generator().manual_seed(3)
    gaps = []
    for steps in (20, 200):
        ts = sampler.set_timesteps(steps).tolist()
        x = torch.randn(16000, 2, generator=g, dtype=torch.float64)
        V = 1.0
        for i, t in enumerate(ts):
            a = float(schedule.alphas_cumprod[t])
            a_prev = float(schedule.alphas_cumprod[ts[i + 1]]) if i + 1 < len(ts) else 1.0
            sig2 = (1 - a_prev) / (1 - a) * (1 - a / a_prev)
            c = ((a_prev * a) ** 0.5 * s2 + ((1 - a_prev - sig2) * (1 - a)) ** 0.5) / (
                a * s2 + 1 - a
            )
            V = c * c * V + sig2
            x0 = _gaussian_x0(x, t, schedule, mu, s2)
            x = sampler.step(x0, t, x, eta=1.0, generator=g).prev_sample
        assert float(x.mean()) == pytest.approx(mu, abs=0.01)
        assert float(x.var()) == pytest.approx(V, rel=0.03)
        gaps.append(abs(V - s2))
    assert gaps[1] < gaps[0] and gaps[1] < 0.1 * s2  # plug-in posterior mean: slow to close


def test_clip_and_errors():
    sampler = make_sampler("ddim", make_schedule("cosine", 100), clip_sample=1.0)
    sampler.set_timesteps(5)
    x = torch.zeros(2, 3)
    t_last = int(sampler.timesteps[-1])
    out = sampler.step(torch.full((2, 3), 4.0), t_last, x)
    assert out.pred_original_sample.max() == 1.0
    assert out.prev_sample.max() == pytest.approx(1.0)  # the last step returns the clipped x0
    with pytest.raises(ValueError, match="not in the inference schedule"):
        sampler.step(x, 3, x)
    with pytest.raises(ValueError, match="num_inference_steps"):
        sampler.set_timesteps(0)
    with pytest.raises(ValueError, match="not both"):
        sampler.step(x, t_last, x, eta=1.0, generator=torch.Generator(), variance_noise=x)
