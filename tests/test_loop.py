"""The compiled accept/reject loop (``grainflow.kernels.loop``)."""

from __future__ import annotations

from grainflow.kernels import loop


def test_the_loops_sum_is_numpys_bit_for_bit(rng) -> None:
    """The inflow of a source that changes in time is summed as NumPy sums the grid."""
    for n in [*range(0, 300), 1000, 1025, 4097, 100_001]:
        a = rng.standard_normal(n + 2) * 10.0 ** rng.uniform(-5, 5, n + 2)
        assert loop.pairwise_sum(a, 1, n + 1) == a[1:-1].sum(), n


def test_every_family_declares_its_parameters_and_workspace() -> None:
    assert set(loop.ADVANCE) == set(loop.FAMILIES)
    for what, prm, ws in loop.FAMILIES.values():
        assert what and prm[:2] == ("dx", "alpha") and ws
