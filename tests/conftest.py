import numpy as np
import pytest


def random_states(model, n, seed=0):
    """Random q, v, tau, fext, gravity batches in the generated-code conventions."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, model.nq))
    q[:, 3:7] /= np.linalg.norm(q[:, 3:7], axis=1, keepdims=True)
    q[:, 7:] = rng.uniform(-np.pi, np.pi, size=(n, model.nq - 7))
    v = rng.normal(size=(n, model.nv))
    tau = rng.normal(scale=500.0, size=(n, model.nv - 6))
    fext = rng.normal(scale=1000.0, size=(n, 6 * len(model.bodies)))
    g = np.tile(model.gravity, (n, 1))
    return q, v, tau, fext, g


@pytest.fixture(scope="session")
def cat():
    from derive.model import load_model
    return load_model()
