"""generators: which plants read one noise generator, and chunk cuts that keep them together."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import fpik_pin as fp
from fpik_pin.generators import generator_ids, joined, keep_together
from fpik_pin.sensors import RegisteredPlant


def test_a_plant_reads_its_generator_and_its_bit_generator_unless_noise_free(exact):
    rng = np.random.default_rng(3)
    noisy = fp.ModelPlant(exact, 1e-4, 0.0, rng=rng)
    same_stream = fp.ModelPlant(exact, 0.0, 1e-4, rng=np.random.Generator(rng.bit_generator))
    assert generator_ids(noisy) & generator_ids(same_stream) == {id(rng.bit_generator)}
    assert generator_ids(RegisteredPlant(noisy)) == generator_ids(noisy)
    assert generator_ids(fp.ModelPlant(exact, rng=rng)) == set()  # noise-free: reads nothing
    assert generator_ids(RegisteredPlant(fp.ModelPlant(exact, rng=rng))) == set()


@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_keep_together_moves_cuts_out_of_every_span_and_only_forward(data):
    sizes = data.draw(st.lists(st.integers(1, 9), min_size=1, max_size=12))
    n = sum(sizes)
    pairs = st.tuples(st.integers(0, n - 1), st.integers(0, n - 1))
    spans = [tuple(sorted(p)) for p in data.draw(st.lists(pairs, max_size=4))]
    out = keep_together(sizes, spans)
    assert sum(out) == n and all(size >= 1 for size in out)
    cuts, wanted = np.cumsum(out)[:-1], np.cumsum(sizes)[:-1]
    assert not any(a < cut <= b for cut in cuts for a, b in spans)
    # Every cut kept is a planned one moved forward past spans only, never backward.
    for cut in cuts:
        before = wanted[wanted <= cut]
        assert len(before) and all(
            any(a < c <= b for a, b in spans) for c in range(before[-1], cut)
        )
    if not spans:
        assert out == sizes


@settings(max_examples=200, deadline=None)
@given(spans=st.lists(st.tuples(st.integers(0, 30), st.integers(0, 30)), max_size=6))
def test_joined_blocks_are_disjoint_and_hold_exactly_the_spans_tasks(spans):
    spans = [tuple(sorted(span)) for span in spans]
    blocks = joined(spans)
    assert all(b1 < a2 for (_, b1), (a2, _) in itertools.pairwise(blocks))
    covered = {i for a, b in spans for i in range(a, b + 1)}
    assert covered == {i for a, b in blocks for i in range(a, b + 1)}
