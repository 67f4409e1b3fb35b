"""Shared test helpers."""

import os
import tempfile

import numpy as np
import pytest


def pytest_configure(config):
    """The tests keep what they measure (the execution choices) in a folder of their own, never
    in the user's cache, but share Taichi's compiled kernels with the user's runs (its offline
    cache is keyed by the kernels' code, so sharing it changes no result, only the compile time).
    Subprocesses the tests start inherit both."""
    from tcement import usercache

    taichi = usercache.taichi_cache_dir()  # the user's, before the folder below replaces theirs
    if taichi is not None:
        os.environ["TCEMENT_TAICHI_CACHE_DIR"] = taichi
    os.environ["TCEMENT_CACHE_DIR"] = tempfile.mkdtemp(prefix="tcement-test-cache-")


@pytest.fixture
def compiled_kernels(monkeypatch):
    """The names of the Taichi kernels compiled from now on (a list that grows): a kernel is
    counted when it is materialized for a key it has not compiled before."""
    from taichi.lang import kernel_impl

    compiled = []
    real = kernel_impl.Kernel.materialize

    def count(self, key=None, args=None, arg_features=None):
        if (key if key is not None else (self.func, 0, self.autodiff_mode)) not in self.compiled_kernels:
            compiled.append(self.func.__name__)
        return real(self, key, args, arg_features)

    monkeypatch.setattr(kernel_impl.Kernel, "materialize", count)
    return compiled


class BobEnergy:
    """Energy (J) of a pendulum's bob alone: its kinetic energy, its weight's potential and the
    rod's elastic energy, with the pairing of ``Simulation.energy`` (kinetic from the backward
    difference, potentials averaged over X(n) and X(n-1)). What the bob loses is the most the rest
    of the scene can receive from it, so a scene's total energy may not rise by more than the
    integration noise plus a small part of that."""

    def __init__(self, builder, sim):
        self.sim = sim
        self.pivot, self.bob = builder.pendulum
        t = builder.link_table()
        rod = np.nonzero((t.pairs[:, 0] == self.pivot) & (t.pairs[:, 1] == self.bob))[0][0]
        self.k, self.length = float(t.k[rod]), float(t.rest[rod])
        self.m = float(builder.masses()[self.bob])
        self.g = np.asarray(builder.gravity, dtype=np.float64)

    def __call__(self) -> float:
        x, xp = self.sim.positions(), self.sim.previous_positions()

        def pot(y):
            d = np.linalg.norm(y[self.bob] - y[self.pivot])
            return 0.5 * self.k * (d - self.length) ** 2 - self.m * float(y[self.bob] @ self.g)

        v = (x[self.bob] - xp[self.bob]) / self.sim.dt
        return 0.5 * self.m * float(v @ v) + 0.5 * (pot(x) + pot(xp))


@pytest.fixture
def bob_energy():
    return BobEnergy
