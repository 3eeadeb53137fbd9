"""Scenario.robustness: the draws of `dynshape robustness` as numpy arrays."""

import numpy as np

import dynshape


def test_robustness_returns_per_draw_arrays_and_is_seeded():
    s = dynshape.Scenario.builtin("peg")
    r = s.robustness(draws=8, seed=3)
    assert r.draws == 8 and r.seed == 3
    for a in (r.feasible, r.condition_number, r.precision_angle_deg, r.success_probability):
        assert isinstance(a, np.ndarray) and a.shape == (8,)
    assert r.feasible.dtype == bool
    ok = r.feasible
    assert np.all(np.isfinite(r.condition_number[ok])) and np.all(r.condition_number[ok] >= 1.0)
    assert r.feasible_fraction == ok.mean()
    # The same seed draws the same models; another seed other ones.
    again = s.robustness(draws=8, seed=3)
    np.testing.assert_array_equal(again.condition_number, r.condition_number)
    other = s.robustness(draws=8, seed=4)
    assert not np.array_equal(other.condition_number, r.condition_number)
    q = r.quantiles("condition_number")
    assert sorted(q) == [0.05, 0.25, 0.5, 0.75, 0.95]
    assert q[0.05] <= q[0.5] <= q[0.95]
    assert r.to_dict()["robustness"]["seed"] == 3


def test_without_uncertainty_every_draw_is_the_nominal_model():
    zero = [
        "uncertainty.object_mass_kg",
        "uncertainty.object_com_m",
        "uncertainty.object_inertia_rel",
        "uncertainty.mu",
        "uncertainty.contact_position_m",
        "uncertainty.joint_offset_rad",
        "uncertainty.link_mass_rel",
    ]
    s = dynshape.Scenario.builtin("peg").with_overrides({field: 0.0 for field in zero})
    r = s.robustness(draws=3)
    assert np.all(r.condition_number == r.nominal_condition_number)
