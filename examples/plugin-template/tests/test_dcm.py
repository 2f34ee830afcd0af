import numpy as np

import zmpbench
from zmpbench.testing import check_generator


def test_conforms():
    check_generator("dcm-preview")


def test_dcm_weights_sum_to_one():
    gen = zmpbench.make("dcm-preview", preview_samples=100)
    gen.setup(zmpbench.CartTable())
    assert abs(gen.weights.sum() - 1.0) < 1e-12


def test_tracks_the_reference_on_a_ramped_walk():
    ref = zmpbench.get_scenario("straight:ramped")
    traj = zmpbench.run(zmpbench.make("dcm-preview"), ref)
    assert traj.ok
    model = zmpbench.CartTable()
    assert np.abs(model.zmp(traj.com) - ref.zmp).max() < 1e-9  # by construction
