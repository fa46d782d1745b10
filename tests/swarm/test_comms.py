"""Comms model: perfect = truth; delay from the ring buffer; TDMA slots; dropout and range noise."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hippojax.swarm import comms as cm

DT = jnp.asarray(0.1)
X = jnp.asarray([[0.0, 0.0, 5.0], [3.0, 0.0, 5.0], [0.0, 4.0, 6.0], [-2.0, -1.0, 4.0]])
N_STAT = 400  # samples for the statistical checks
# 4 sigma of a binomial proportion / of a sample std over N_STAT * 12 draws: flaky < 1e-4.
_PROPORTION_TOLERANCE = 4 * np.sqrt(0.2 * 0.8 / (N_STAT * 12))
_STD_REL_TOLERANCE = 4 / np.sqrt(2 * N_STAT * 12)


def _truth(x):
    return np.asarray(x)[None, :, :] - np.asarray(x)[:, None, :]


@pytest.fixture(scope="module")
def step():
    return jax.jit(cm.comms_step)


def test_perfect_is_truth(step):
    p = cm.CommsParams.perfect()
    s = cm.comms_init(p, X, jax.random.key(0))
    x1 = X + jnp.asarray([0.3, -0.2, 0.1])[None] * jnp.arange(4.0)[:, None]
    rel, s = step(p, s, x1, DT)
    np.testing.assert_allclose(np.asarray(rel), _truth(x1), atol=1e-12)


def test_delay_reads_the_past(step):
    p = cm.CommsParams.create(delay_s=0.3, history=5)
    s = cm.comms_init(p, X, jax.random.key(0))
    xs = [X + 0.1 * k * jnp.asarray([1.0, 2.0, 0.0])[None] * jnp.arange(4.0)[:, None] for k in range(1, 7)]
    for x in xs:
        rel, s = step(p, s, x, DT)
    np.testing.assert_allclose(np.asarray(rel), _truth(xs[-1 - 3]), atol=1e-12)  # 0.3 s = 3 steps ago


def test_tdma_updates_only_the_slot_sender(step):
    p = cm.CommsParams.create(slot_s=0.2)  # 2 steps per slot, sender 0 in steps 0-1, sender 1 in 2-3 ...
    s = cm.comms_init(p, X, jax.random.key(0))
    x1 = X + 1.0
    x1 = x1.at[1].add(jnp.asarray([2.0, 0.0, 0.0]))
    rel, s = step(p, s, x1, DT)  # step 0: only sender 0 is heard
    truth0 = _truth(X)
    truth1 = _truth(x1)
    np.testing.assert_allclose(np.asarray(rel[:, 0]), truth1[:, 0], atol=1e-12)
    np.testing.assert_allclose(np.asarray(rel[:, 1]), truth0[:, 1], atol=1e-12)


def test_dropout_rate_and_range_noise(step):
    sigma = 0.5
    p = cm.CommsParams.create(dropout=0.2, range_sigma=sigma)
    s = cm.comms_init(p, X, jax.random.key(3))
    true_r = np.linalg.norm(_truth(X), axis=-1)
    off = ~np.eye(4, dtype=bool)
    fresh, errs = [], []
    for _ in range(N_STAT):
        rel, s = step(p, s, X, DT)
        fresh.append(np.asarray(s.age)[off] == 0)
        errs.append((np.linalg.norm(np.asarray(rel), axis=-1) - true_r)[off][np.asarray(s.age)[off] == 0])
    rate = 1.0 - np.mean(np.concatenate(fresh))
    assert abs(rate - 0.2) < _PROPORTION_TOLERANCE, rate
    e = np.concatenate(errs)
    assert abs(np.std(e) / sigma - 1.0) < _STD_REL_TOLERANCE, np.std(e)


def test_validation_names_the_field():
    with pytest.raises(ValueError, match="dropout"):
        cm.CommsParams.create(dropout=1.5)
    with pytest.raises(ValueError, match="history"):
        cm.CommsParams.create(history=0)


def test_dead_reckoning_recovers_the_present_under_delay(step):
    # constant velocities: the delayed fix extrapolated by its velocity, minus the receiver's own
    # displacement since the ping, is exactly x_j(t) - x_i(t) (round-off only)
    V = jnp.asarray([[0.1, 0.0, 0.0], [-0.2, 0.1, 0.0], [0.0, 0.3, -0.1], [0.05, 0.05, 0.05]])
    for dr, exact in ((1.0, True), (0.0, False)):
        p = cm.CommsParams.create(delay_s=0.3, history=6, dead_reckoning=dr)
        s = cm.comms_init(p, X, jax.random.key(0))
        for k in range(1, 10):
            x = X + V * (k * float(DT))
            rel, s = step(p, s, x, DT)
        err = np.abs(np.asarray(rel) - _truth(x)).max()
        assert (err < 1e-12) if exact else (err > 0.05), (dr, err)


def test_one_message_per_tdma_slot(step):
    # slot 0.4 s = 4 steps: sender 0's range is measured once, at the slot's first step, and its
    # noise is not re-drawn (nor averaged) during the slot
    p = cm.CommsParams.create(slot_s=0.4, range_sigma=0.5)
    s = cm.comms_init(p, X, jax.random.key(1))
    seen = []
    for _ in range(4):
        rel, s = step(p, s, X, DT)
        seen.append(np.asarray(rel[1, 0]))
    np.testing.assert_array_equal(seen[1], seen[0])
    np.testing.assert_array_equal(seen[3], seen[0])
    assert np.abs(np.linalg.norm(seen[0]) - np.linalg.norm(_truth(X)[1, 0])) > 1e-6  # it is noisy
    np.testing.assert_array_equal(np.asarray(s.age)[1, 0], 3)  # 3 steps since the ping
