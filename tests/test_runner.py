import numpy as np
import pytest

from zmpbench import OnlineGenerator, run
from zmpbench.errors import ShortStandingWarning
from zmpbench.generators.base import check_positive
from zmpbench.scenarios import reference_from_array


class Spy(OnlineGenerator):
    """Records every window it is given and holds the CoM above the current reference."""

    def __init__(self, preview: int = 10, fail_at: int = -1, nan_at: int = -1, shape=(3, 2)):
        super().__init__()
        check_positive("preview", preview + 1, integer=True)
        self.preview = preview
        self.fail_at = fail_at
        self.nan_at = nan_at
        self.shape = shape
        self.windows: list[np.ndarray] = []

    @property
    def preview_samples(self) -> int:
        return self.preview

    def reset(self, x0, zmp0):
        self.k = 0

    def step(self, window):
        self.windows.append(window)
        if self.k == self.fail_at:
            raise RuntimeError("boom at the third tick")
        state = np.zeros(self.shape)
        state[0] = window[0]
        if self.k == self.nan_at:
            state[1, 0] = np.nan
        self.k += 1
        return state, None


def ramp_reference(n=60):
    t = np.arange(n) * 0.005
    z = np.zeros((n, 2))
    z[30:, 0] = np.linspace(0, 1, n - 30)
    return reference_from_array(t, z)


def test_window_has_exactly_preview_plus_one_samples_and_is_padded():
    ref = ramp_reference()
    spy = Spy(preview=10)
    traj = run(spy, ref)
    assert traj.ok, traj.error
    assert len(spy.windows) == ref.n
    assert all(w.shape == (11, 2) for w in spy.windows)
    for k, w in enumerate(spy.windows):
        expected = ref.zmp[np.minimum(np.arange(k, k + 11), ref.n - 1)]
        assert np.array_equal(w, expected)
    assert traj.preview_samples == 10
    # a window is a copy: the generator cannot reach the rest of the reference through it
    assert spy.windows[0].base is None or spy.windows[0].base.shape == (11, 2)


def test_failures_become_failed_trajectories():
    ref = ramp_reference()
    for spy, fragment in [
        (Spy(fail_at=2), "boom at the third tick"),
        (Spy(nan_at=5), "not finite"),
        (Spy(shape=(2, 2)), "expected (3, 2)"),
    ]:
        traj = run(spy, ref)
        assert traj.status == "failed"
        assert fragment in traj.error


def test_short_standing_warns():
    ref = ramp_reference()  # stands for 31 samples (the ramp starts at 0)
    with pytest.warns(ShortStandingWarning, match="stands still for 31 samples"):
        traj = run(Spy(preview=40), ref)
    assert any("stands still" in w for w in traj.extras["warnings"])
