"""The project's G1 MJCF: structure, and fidelity to the published figures (reference model)."""

from __future__ import annotations

import mujoco
import numpy as np

from cmr_deploy.sim.mjcf import DEFAULT_ROBOT, ROBOTS_DIR


def hinge_names(m: mujoco.MjModel) -> list[str]:
    return [m.joint(j).name for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]


def test_model_structure():
    m = mujoco.MjModel.from_xml_path(str(DEFAULT_ROBOT))
    assert m.nmesh == 0, "primitive geometry only"
    assert len(hinge_names(m)) == 29 and m.nu == 29
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE and m.body(m.jnt_bodyid[0]).name == "pelvis"
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "imu_in_pelvis") >= 0
    # every actuator drives its own joint, with armature and an effort limit
    assert sorted(m.actuator_trnid[:, 0]) == sorted(range(1, 30))
    assert np.all(m.dof_armature[6:] > 0) and np.all(m.actuator_forcerange[:, 1] > 0)
    knee = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "left_knee_joint")
    assert m.jnt_actfrcrange[knee, 1] == 139


def test_scene_compiles_with_floor():
    m = mujoco.MjModel.from_xml_path(str(ROBOTS_DIR / "scene.xml"))
    assert any(m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE for g in range(m.ngeom))


def _with_armature(path, armature: dict[str, float]) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_file(str(path))
    for j in spec.joints:
        if j.name in armature:
            j.armature = armature[j.name]
    return spec.compile()


def _full_mass(m: mujoco.MjModel, d: mujoco.MjData, dst: np.ndarray) -> None:
    """Dense joint-space inertia matrix (mj_fullM takes d.qM before MuJoCo 4, d itself since)."""
    if hasattr(d, "qM"):
        mujoco.mj_fullM(m, dst, d.qM)
    else:
        mujoco.mj_fullM(m, d, dst)


def test_fidelity_to_reference(reference_g1):
    ours = mujoco.MjModel.from_xml_path(str(DEFAULT_ROBOT))
    arm = {ours.joint(j).name: float(ours.dof_armature[ours.jnt_dofadr[j]]) for j in range(1, ours.njnt)}
    ref = _with_armature(reference_g1, arm)
    ours = _with_armature(DEFAULT_ROBOT, arm)

    # same joint names, order and ranges
    names = [ours.joint(j).name for j in range(ours.njnt)]
    assert names == [ref.joint(j).name for j in range(ref.njnt)]
    np.testing.assert_allclose(ours.jnt_range, ref.jnt_range, atol=1e-9)
    np.testing.assert_allclose(ours.jnt_axis, ref.jnt_axis, atol=1e-9)

    # each body's mass within 1 %, total within 0.5 %
    bodies = [ref.body(b).name for b in range(1, ref.nbody)]
    assert sorted(bodies) == sorted(ours.body(b).name for b in range(1, ours.nbody))
    for b in bodies:
        mr, mo = ref.body(b).mass[0], ours.body(b).mass[0]
        assert abs(mo - mr) <= 0.01 * mr, f"{b}: mass {mo} vs {mr}"
    assert abs(ours.body_mass.sum() - ref.body_mass.sum()) <= 0.005 * ref.body_mass.sum()

    # at 50 random configurations: body positions within 1 mm, mass matrix within 2 % (rel. Frobenius)
    rng = np.random.default_rng(0)
    dr, do = mujoco.MjData(ref), mujoco.MjData(ours)
    ids_r = [mujoco.mj_name2id(ref, mujoco.mjtObj.mjOBJ_BODY, b) for b in bodies]
    ids_o = [mujoco.mj_name2id(ours, mujoco.mjtObj.mjOBJ_BODY, b) for b in bodies]
    lo, hi = ref.jnt_range[1:, 0], ref.jnt_range[1:, 1]
    for _ in range(50):
        q = rng.uniform(lo, hi)
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        for m, d in ((ref, dr), (ours, do)):
            d.qpos[:3] = (0.1, -0.2, 0.8)
            d.qpos[3:7] = quat
            d.qpos[7:] = q
            mujoco.mj_forward(m, d)
        np.testing.assert_allclose(do.xpos[ids_o], dr.xpos[ids_r], atol=1e-3)
        mr, mo = np.zeros((ref.nv, ref.nv)), np.zeros((ours.nv, ours.nv))
        _full_mass(ref, dr, mr)
        _full_mass(ours, do, mo)
        rel = np.linalg.norm(mo - mr) / np.linalg.norm(mr)
        assert rel <= 0.02, f"mass matrix differs by {rel:.4f}"
