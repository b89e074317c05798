"""Widening a trained generator (train.widen): the same outputs, copies set apart, bad shapes."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch

from shaddr_core.nets import GeneratorConfig, GeometryGenerator, TextureGenerator
from shaddr_core.train.widen import widen_state, widening_problem

NARROW = GeneratorConfig(backbone_channels=(4, 6), dilations=(1, 1),
                         head_channels=((6, 4), (4, 3), (3, 2)))
WIDE = replace(NARROW, backbone_channels=(8, 13), head_channels=((12, 5), (4, 6), (3, 5)))


def _trained(net: torch.nn.Module) -> torch.nn.Module:
    """Random weights of a trained net's spread (biases too, which start at 0 otherwise)."""
    torch.manual_seed(1)
    with torch.no_grad():
        for p in net.parameters():
            p.normal_(0.0, 0.3)
    return net.double()


def _inputs(n: int = 11) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(2)
    coarse = (torch.rand(1, 1, n, n, n, generator=g) > 0.4).double()
    field = torch.randn(1, 8, n, n, n, generator=g, dtype=torch.float64)
    return coarse, torch.randn(1, 8, generator=g, dtype=torch.float64), field


@pytest.mark.parametrize(("half_output", "height"), [(True, 0), (False, 0), (True, 3)])
def test_a_widened_geometry_generator_computes_the_same_outputs(half_output, height):
    have, want = (replace(c, height_period=height) for c in (NARROW, WIDE))
    narrow = _trained(GeometryGenerator(have, half_output))
    wide = GeometryGenerator(want, half_output).double()
    wide.load_state_dict(widen_state(narrow.state_dict(), have, want, noise=0.0))
    coarse, vector, field = _inputs()
    with torch.no_grad():
        for code in (vector, field):
            a, b = narrow(coarse, code, level=-1), wide(coarse, code, level=-1)
            assert set(a) == set(b) == ({"fine", "half"} if half_output else {"fine"})
            for k in a:
                assert a[k].abs().max() > 0.01  # the comparison is not between zeros
                torch.testing.assert_close(b[k], a[k], rtol=1e-5, atol=1e-5)


def test_a_widened_texture_generator_computes_the_same_colours():
    have = replace(NARROW, head_channels=((6, 4), (4, 3)))
    want = replace(have, backbone_channels=(5, 9), head_channels=((7, 4), (8, 5)))
    narrow = _trained(TextureGenerator(have))
    wide = TextureGenerator(want).double()
    wide.load_state_dict(widen_state(narrow.state_dict(), have, want, noise=0.0))
    coarse, vector, _ = _inputs()
    with torch.no_grad():
        a, b = narrow(coarse, vector, -vector), wide(coarse, vector, -vector)
    assert a["half"].abs().max() > 0.01
    torch.testing.assert_close(b["half"], a["half"], rtol=1e-5, atol=1e-5)


def test_noise_sets_the_copies_apart_and_keeps_the_outputs_close():
    narrow = _trained(GeometryGenerator(NARROW))
    state = widen_state(narrow.state_dict(), NARROW, WIDE, noise=0.01, seed=3)
    w = state["backbone_layers.0.conv.weight"]
    old = narrow.state_dict()["backbone_layers.0.conv.weight"]
    assert torch.equal(w[:4], old)  # the old channels keep their weights
    assert not torch.equal(w[4:], old)  # their copies do not
    assert (w[4:] - old).abs().max() < 0.1 * old.abs().max()
    # the same seed widens alike (a run's average and trained weights)
    again = widen_state(narrow.state_dict(), NARROW, WIDE, noise=0.01, seed=3)
    assert all(torch.equal(state[k], again[k]) for k in state)
    wide = GeometryGenerator(WIDE).double()
    wide.load_state_dict(state)
    coarse, vector, _ = _inputs()
    with torch.no_grad():
        a, b = narrow(coarse, vector)["fine"], wide(coarse, vector)["fine"]
    assert 0 < (a - b).abs().mean() < 0.02 * a.abs().mean()


@pytest.mark.parametrize(("want", "problem"), [
    (replace(WIDE, backbone_channels=(3, 13)), "narrower"),
    (replace(WIDE, dilations=(2, 1)), "dilations"),
    (replace(WIDE, height_period=3), "height"),
    (replace(WIDE, geometry_features=4), "geometry features"),
    (replace(WIDE, head_channels=((12, 5, 5), (4, 6), (3, 2))), "stages and layers"),
])
def test_widening_names_what_it_cannot_do(want, problem):
    assert widening_problem(NARROW, WIDE) is None
    assert problem in widening_problem(NARROW, want)
    with pytest.raises(ValueError, match=problem):
        widen_state(_trained(GeometryGenerator(NARROW)).state_dict(), NARROW, want)


def test_widening_never_drops_an_input():
    # a texture generator that reads the geometry's features, opened under a preset without
    # them: widening would have cut those weights away
    assert "geometry features" in widening_problem(replace(NARROW, geometry_features=4), WIDE)


def test_weights_of_another_generator_are_refused():
    wider = _trained(GeometryGenerator(replace(NARROW, backbone_channels=(5, 6)))).state_dict()
    with pytest.raises(ValueError, match="backbone_layers.0 has 5 channels, not 4"):
        widen_state(wider, NARROW, WIDE)
