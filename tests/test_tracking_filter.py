"""The specialised filter is filterpy's KalmanFilter arithmetic, only faster; the IMM matrix reads rows as "from"."""

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from guardian.config import TrackingConfig
from guardian.tracking.motion import H, ConstantVelocity, PositionKalmanFilter, TrackFilter, imm_transition, inverse_3x3


def random_spd(rng, n):
    a = rng.normal(size=(n, n))
    return a @ a.T + n * np.eye(n)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_predict_and_update_equal_filterpys(seed):
    rng = np.random.default_rng(seed)
    model = ConstantVelocity()
    reference, ours = KalmanFilter(dim_x=6, dim_z=3), PositionKalmanFilter()
    x, p, r = rng.normal(size=(6, 1)), random_spd(rng, 6), random_spd(rng, 3)
    for kf in (reference, ours):
        kf.x, kf.P, kf.H, kf.R = x.copy(), p.copy(), H, r
    f, q = model.transition(0.2), sum(model.noise(0.2)) * 0.7
    for _ in range(3):
        z = rng.normal(size=3)
        for kf in (reference, ours):
            kf.predict(F=f, Q=q)
            kf.update(z)
        np.testing.assert_allclose(ours.x, reference.x, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(ours.P, reference.P, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(ours.K, reference.K, rtol=1e-10, atol=1e-12)
        assert ours.mahalanobis == pytest.approx(reference.mahalanobis, rel=1e-10)
        assert ours.log_likelihood == pytest.approx(reference.log_likelihood, rel=1e-10)


def test_innovate_gives_the_nis_before_any_update():
    kf = PositionKalmanFilter()
    kf.x = np.zeros((6, 1))
    kf.P = np.eye(6)
    r = np.eye(3) * 0.25
    kf.innovate(np.array([1.25, 0.0, 0.0]), r)
    assert kf.nis == pytest.approx(1.25**2 / 1.25)  # y' S^-1 y with S = 1.25 I
    np.testing.assert_array_equal(kf.x, np.zeros((6, 1)))  # the state is untouched


def test_inverse_3x3_matches_numpy():
    s = random_spd(np.random.default_rng(5), 3)
    np.testing.assert_allclose(inverse_3x3(s), np.linalg.inv(s), rtol=1e-12)


def test_process_noise_is_filterpys_piecewise_white_noise_split_by_axis():
    from filterpy.common import Q_discrete_white_noise

    horizontal, vertical = ConstantVelocity().noise(0.2)
    expected = Q_discrete_white_noise(2, dt=0.2, var=1.0, block_size=3, order_by_dim=False)
    np.testing.assert_allclose(horizontal + vertical, expected)
    assert vertical[2, 2] == expected[2, 2] and vertical[0, 0] == 0.0 and horizontal[2, 5] == 0.0


def test_imm_rows_are_from_and_filterpy_reads_them_so():
    m = imm_transition(0.95, 0.7)
    np.testing.assert_allclose(m.sum(axis=1), 1.0)
    config = TrackingConfig(manoeuvre="imm", imm={"quiet_stay_probability": 0.95, "manoeuvre_stay_probability": 0.7})
    flt = TrackFilter(config, ConstantVelocity(), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), np.eye(3))
    flt.imm.mu = np.array([1.0, 0.0])  # certainly quiet now ...
    flt.imm._compute_mixing_probabilities()
    assert flt.imm.cbar == pytest.approx([0.95, 0.05])  # ... so quiet next with P(quiet -> quiet)


def test_adaptive_noise_grows_with_the_innovations_and_is_bounded():
    config = TrackingConfig()
    flt = TrackFilter(config, ConstantVelocity(), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), np.eye(3) * 0.25)
    for _ in range(20):
        flt._adapt(0.5)  # innovations smaller than the model allows: sigma_a at its floor
    assert flt.scale == 1.0
    flt._adapt(4.5)
    assert 1.0 < flt.scale < config.adaptive.max_scale
    for _ in range(20):
        flt._adapt(1000.0)
    assert flt.scale == config.adaptive.max_scale
