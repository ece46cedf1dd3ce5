"""The denoiser's v output: Ĥ_0 = sqrt(ᾱ_t) H_t − sqrt(1 − ᾱ_t) v̂, against the same weights
read as a plain x0 head; the skip at low noise; checkpoints and errors."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from s2hgrasp.models.s2hgrasp_net import build_model


def _pair(stand_in_hand, make_small_config):
    base = make_small_config()
    v_cfg = dataclasses.replace(base, denoiser=dataclasses.replace(base.denoiser, output="v"))
    torch.manual_seed(0)
    plain = build_model(base, hand=stand_in_hand).eval()
    v = build_model(v_cfg, hand=stand_in_hand).eval()
    v.load_state_dict(plain.state_dict())  # the same parameter names: loads strictly
    return plain, v


def test_v_output_is_the_reparametrised_head(stand_in_hand, make_small_config):
    plain, v = _pair(stand_in_hand, make_small_config)
    g = torch.Generator().manual_seed(1)
    points = torch.randn(2, 256, 3, generator=g) * 0.05
    x = torch.randn(6, 61, generator=g)
    t = torch.tensor([0, 10, 250, 500, 900, 999])
    with torch.no_grad():
        scene, _ = plain.encode(points)
        head = plain.denoiser(x, t, scene=scene)  # the x0 model's output is the raw head
        a = plain.schedule.alphas_cumprod[t].float().unsqueeze(-1)
        want = a.sqrt() * x - (1 - a).sqrt() * head
        got = v.denoiser(x, t, scene=scene)
        ref = v.denoiser.forward_reference(x, t, v.denoiser.memory_tokens(scene))
    torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(ref, want, rtol=1e-5, atol=1e-5)
    # At t = 0 the prediction is H_t up to sqrt(1 − ᾱ_0) times the head; at t = T − 1 it is
    # (almost) minus the head.
    assert (got[0] - x[0]).abs().max() <= (1 - a[0]).sqrt() * head[0].abs().max() + 1e-6
    assert (1 - a[0]).sqrt() < 0.05 and a[-1] < 1e-3
    torch.testing.assert_close(got[-1], -head[-1], rtol=0, atol=0.05 * head[-1].abs().max())


def test_v_output_trains_and_its_state_dict_matches(stand_in_hand, make_small_config, small_batch):
    plain, v = _pair(stand_in_hand, make_small_config)
    assert set(v.state_dict()) == set(plain.state_dict())  # ᾱ is rebuilt, not saved
    v.train()
    v(small_batch).total.backward()
    grads = [p.grad for p in v.denoiser.out.parameters()]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)


def test_unknown_output_is_refused(stand_in_hand, make_small_config):
    base = make_small_config()
    bad = dataclasses.replace(base, denoiser=dataclasses.replace(base.denoiser, output="eps"))
    with pytest.raises(ValueError, match="output must be x0, v or edm"):
        build_model(bad, hand=stand_in_hand)


def test_edm_output_matches_the_sigma_form(stand_in_hand, make_small_config):
    """output edm: Ĥ_0 = c_skip x̃ + c_out F with x̃ = H_t / sqrt(ᾱ), σ² = (1 − ᾱ)/ᾱ, written
    out here in σ; σ_d = 1 is the v output with the head's sign flipped."""
    base = make_small_config()
    torch.manual_seed(0)
    plain = build_model(base, hand=stand_in_hand).eval()
    g = torch.Generator().manual_seed(2)
    points = torch.randn(2, 256, 3, generator=g) * 0.05
    x = torch.randn(4, 61, generator=g)
    t = torch.tensor([0, 200, 600, 998])
    with torch.no_grad():
        scene, _ = plain.encode(points)
        head = plain.denoiser(x, t, scene=scene)
        a = plain.schedule.alphas_cumprod[t].double().unsqueeze(-1)
        sigma = ((1 - a) / a).sqrt()
        for sd in (0.2, 1.0):
            cfg = dataclasses.replace(
                base, denoiser=dataclasses.replace(base.denoiser, output="edm", sigma_data=sd)
            )
            edm = build_model(cfg, hand=stand_in_hand).eval()
            edm.load_state_dict(plain.state_dict())
            got = edm.denoiser(x, t, scene=scene).double()
            c_skip = sd**2 / (sigma**2 + sd**2)
            c_out = sigma * sd / (sigma**2 + sd**2).sqrt()
            want = c_skip * x.double() / a.sqrt() + c_out * head.double()
            torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-5)
            if sd == 1.0:
                vform = a.sqrt() * x.double() + (1 - a).sqrt() * head.double()
                torch.testing.assert_close(got, vform, rtol=1e-4, atol=1e-5)
    bad = dataclasses.replace(
        base, denoiser=dataclasses.replace(base.denoiser, output="edm", sigma_data=0.0)
    )
    with pytest.raises(ValueError, match="sigma_data must be > 0"):
        build_model(bad, hand=stand_in_hand)
