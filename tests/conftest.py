import signal

import pytest


@pytest.fixture
def time_guard():
    """Fail instead of hanging (a lock deadlock, a reader stuck on a bad file): 30 s a test."""
    def boom(*_):
        raise TimeoutError("test exceeded 30 s")
    old = signal.signal(signal.SIGALRM, boom)
    signal.alarm(30)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


@pytest.fixture(scope="module")
def world():
    """One in-process world per test module (tests/world and others that ask for it)."""
    from adverse_ros.world.simulator import World
    w = World()
    yield w
    w.close()


@pytest.fixture
def fast_bo(monkeypatch):
    """BO with few restarts and a short (still exact, still seeded) fit, its proposals made
    ahead in a thread of this process (a spawned proposal process would not see the patch)."""
    from concurrent.futures import ThreadPoolExecutor

    import botorch.fit

    import adverse_ros.attack.campaign as campaign_mod
    import adverse_ros.attack.config as config_mod
    fast, fit = config_mod.make_strategy, botorch.fit.fit_gpytorch_mll
    monkeypatch.setattr(config_mod, "make_strategy", lambda *a, **k: fast(
        *a, **k, **({"num_restarts": 2, "raw_samples": 16, "mc_samples": 16}
                    if a[0] == "bo" else {})))
    monkeypatch.setattr(botorch.fit, "fit_gpytorch_mll",
                        lambda mll: fit(mll, optimizer_kwargs={"options": {"maxiter": 15}}))
    monkeypatch.setattr(campaign_mod, "proposal_process", lambda imports=(): ThreadPoolExecutor(1))
