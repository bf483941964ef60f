"""The recorder's vectorised joint transforms equal Rerun's own UrdfJoint.compute_transform."""

from __future__ import annotations

import numpy as np
import pytest
from rerun.urdf import UrdfTree

from app.recording.recorder import JointKinematics
from tests.conftest import HMM_URDF, IIWA_URDF, RAIL_URDF


@pytest.mark.parametrize("urdf", [HMM_URDF, RAIL_URDF, IIWA_URDF], ids=lambda p: p.stem)
def test_joint_transforms_match_rerun(urdf, rng: np.random.Generator) -> None:
    tree = UrdfTree.from_file_path(urdf)
    joints = [j for j in tree.joints() if j.joint_type in ("revolute", "prismatic")]
    kin = JointKinematics(tree, [j.name for j in joints])
    values = np.array([[rng.uniform(j.limit_lower, j.limit_upper) for j in joints] for _ in range(5)])
    translation, quat = kin.transforms(values)
    for t in range(values.shape[0]):
        for i, joint in enumerate(joints):
            ref = joint.compute_transform(float(values[t, i]), clamp=False)
            ref_t = np.array(ref.translation.as_arrow_array().to_pylist()[0])
            ref_q = np.array(ref.quaternion.as_arrow_array().to_pylist()[0])
            np.testing.assert_allclose(translation[t, i], ref_t, atol=1e-6)
            assert abs(abs(quat[t, i] @ ref_q) - 1.0) < 1e-6  # same rotation (q and -q are equal)
