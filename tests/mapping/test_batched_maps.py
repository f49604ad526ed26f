"""BatchedMaps and BatchedStrengthMapper: one field's maps alone equal the same field in a
batch to the bit, and StrengthMapper's to round-off."""

from __future__ import annotations

import numpy as np
import pytest

from lsrc_env.mapping.batched_maps import BatchedMaps, BatchedStrengthMapper
from lsrc_env.mapping.maps import MapGrid, StrengthMapper

GRID = MapGrid.from_extent(0.0, 4.0, 0.0, 3.0, 0.25)


def _steps(rng, m):
    xy = rng.uniform([0.2, 0.2], [3.8, 2.8], (m, 2))
    return xy, np.exp(rng.normal(0.3, 0.5, m)), rng.uniform(-0.2, 1.0, m)


@pytest.mark.parametrize("prior", ["running", 1.7])
@pytest.mark.parametrize("noise_from_r2", [False, True])
def test_single_mapper_is_a_field_of_the_batch_and_strength_mappers_to_round_off(
        prior, noise_from_r2):
    rng = np.random.default_rng(3)
    single = BatchedStrengthMapper(GRID, prior_mean=prior, noise_from_r2=noise_from_r2,
                                   capacity=40)
    ref = StrengthMapper(GRID, prior_mean=prior, noise_from_r2=noise_from_r2)
    batch = BatchedMaps(3, GRID, 40, noise_from_r2=noise_from_r2)
    for i in range(3):
        batch.reset(i, prior)
    for _ in range(12):
        xy, alpha, r2 = _steps(rng, int(rng.integers(1, 3)))
        single.add_measurements(xy, alpha, r2)
        ref.add_measurements(xy, alpha, r2)
        # Field 1 gets the same footsteps; fields 0 and 2 others (or none).
        other = _steps(rng, 2)
        field = np.array([0] * 2 + [1] * len(alpha), dtype=np.int64)
        batch.update(field, np.vstack([other[0], xy]), np.concatenate([other[1], alpha]),
                     np.concatenate([other[2], r2]))
    np.testing.assert_array_equal(single.maps.w_alpha[0], batch.w_alpha[1])
    np.testing.assert_array_equal(single.maps.var_alpha[0], batch.var_alpha[1])
    np.testing.assert_array_equal(single.maps.w_fitness[0], batch.w_fitness[1])
    assert single.alpha_gp.prior_mean_value == batch.prior_alpha[1]
    assert single.n_measurements == ref.n_measurements
    np.testing.assert_allclose(single.mean_map(), ref.mean_map(), rtol=0, atol=1e-10)
    np.testing.assert_allclose(single.std_map(), ref.std_map(), rtol=0, atol=1e-10)
    np.testing.assert_allclose(single.fitness_map(), ref.fitness_map(), rtol=0, atol=1e-10)
    copy = single.copy()
    single.add_measurement(np.array([1.0, 1.0]), 2.0, 0.9)
    assert copy.n_measurements == single.n_measurements - 1


def test_single_mapper_refuses_what_it_does_not_do():
    m = BatchedStrengthMapper(GRID, capacity=2)
    with pytest.raises(ValueError, match="finite R"):
        m.add_measurement(np.array([1.0, 1.0]), 2.0, float("nan"))
    with pytest.raises(ValueError, match="fit_every"):
        m.fit_hyperparameters()
    m.add_measurements(np.array([[1.0, 1.0], [2.0, 2.0]]), [1.0, 2.0], [0.9, 0.8])
    with pytest.raises(ValueError, match="capacity of 2"):
        m.add_measurement(np.array([3.0, 1.0]), 2.0, 0.9)
