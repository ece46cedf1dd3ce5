"""``--device`` names: auto / cpu / cuda / cuda:N, the same rules for training, evaluation and
grasp synthesis."""

import pytest
import torch

from s2hgrasp.devices import resolve_device


def test_auto_and_cpu():
    expected = "cuda" if torch.cuda.is_available() else "cpu"
    assert resolve_device("auto").type == expected
    assert resolve_device("cpu") == torch.device("cpu")


@pytest.mark.parametrize("name", ["tpu7", "mps", "gpu", ""])
def test_unknown_names_are_refused(name):
    with pytest.raises(ValueError, match="unknown device"):
        resolve_device(name)


def test_cuda_without_cuda_is_an_error_not_the_cpu(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("auto") == torch.device("cpu")
    for name in ("cuda", "cuda:1"):
        with pytest.raises(ValueError, match="CUDA is not available"):
            resolve_device(name)


def test_cuda_means_this_process_gpu(monkeypatch):
    # torch.device("cuda", k) needs no GPU to be built: only the choice is checked here
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert resolve_device("cuda", local_rank=3) == torch.device("cuda", 3)
    assert resolve_device("auto", local_rank=1) == torch.device("cuda", 1)
    assert resolve_device("cuda:2", local_rank=1) == torch.device("cuda", 2)
    with pytest.raises(ValueError, match="unknown device"):
        resolve_device("cuda:x")


def test_grasp_synthesis_and_training_share_it():
    from s2hgrasp.engine import distributed
    from s2hgrasp.grasps import synthesize

    assert distributed.resolve_device is resolve_device is synthesize.resolve_device
