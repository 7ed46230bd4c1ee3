"""URDF import: FK against an independent composition of the URDF's own frames, real robots,
mimic joints, odd joint types, and every kind of bad file."""

from __future__ import annotations

import math
import xml.etree.ElementTree as StdET
from pathlib import Path

import numpy as np
import pytest

from ikcore import FileFormatError, IkError, forward_kinematics, presets, site_transforms
from ikcore.io import apply_mimic, import_urdf, load_urdf
from ikcore.io.end_effector import natural_end_effector
from ikcore.model import MAX_BODIES

DATA = Path(__file__).parents[1] / "data"
SHARED = Path(__file__).parents[2].parent / "shared" / "urdf"
needs_shared = pytest.mark.skipif(
    not SHARED.is_dir(), reason=f"real robot URDFs not found at {SHARED} (../shared/urdf beside the repo)"
)


# -- an independent reference: compose the URDF's frames by hand ------------------------------------
def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    k = axis / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _hom(R: np.ndarray, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def reference_link_frames(path: Path, q_of_joint: dict[str, float]) -> dict[str, np.ndarray]:
    """World frame of every link: T_child = T_parent · origin(xyz, rpy) · motion(axis, q).

    Written from the URDF specification only (stdlib XML, own rotation matrices): it shares no
    code with ikcore.
    """
    robot = StdET.parse(path).getroot()
    joints = {}
    for j in robot.findall("joint"):
        o = j.find("origin")
        xyz = [float(v) for v in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()]
        rpy = [float(v) for v in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()]
        a = j.find("axis")
        axis = np.array([float(v) for v in (a.get("xyz") if a is not None else "1 0 0").split()])
        joints[j.find("child").get("link")] = (
            j.get("name"),
            j.get("type"),
            j.find("parent").get("link"),
            xyz,
            rpy,
            axis,
        )
    frames: dict[str, np.ndarray] = {}

    def frame(link: str) -> np.ndarray:
        if link in frames:
            return frames[link]
        if link not in joints:
            frames[link] = np.eye(4)
            return frames[link]
        name, jtype, parent, xyz, rpy, axis = joints[link]
        T_origin = _hom(_rz(rpy[2]) @ _ry(rpy[1]) @ _rx(rpy[0]), xyz)
        qv = q_of_joint.get(name, 0.0)
        if jtype in ("revolute", "continuous"):
            M = _hom(_axis_angle(axis, qv), [0, 0, 0])
        elif jtype == "prismatic":
            M = _hom(np.eye(3), qv * axis / np.linalg.norm(axis))
        else:
            M = np.eye(4)
        frames[link] = frame(parent) @ T_origin @ M
        return frames[link]

    for link in [lk.get("name") for lk in robot.findall("link")]:
        frame(link)
    return frames


def _check_fk_matches(path: Path, seeds=range(5), **kw) -> None:
    model, _ = load_urdf(path, **kw)
    rng = np.random.default_rng(0)
    for _ in seeds:
        q = model.random_q(rng)
        ref = reference_link_frames(
            path,
            {
                n: float(q[model.joint_slice(n)][0])
                for n in model.joint_names
                if model.q_width[model.joint_index(n)] == 1
            },
        )
        kin = forward_kinematics(model, q)
        for link, T_ref in ref.items():
            T = kin.T_world_body[model.body_index(link)]
            np.testing.assert_allclose(T, T_ref, atol=1e-10, err_msg=f"{path.name}: link {link}")


# -- the project's own small URDFs -----------------------------------------------------------------------
def test_two_link_urdf_structure_and_fk() -> None:
    imp = import_urdf(DATA / "two_link.urdf")
    m = imp.model
    assert m.name == "two_link"
    assert m.body_names == ("base", "upper", "lower", "tool")
    assert m.dof_names == ("shoulder", "elbow")
    assert m.site_names == ("tool",)  # the one leaf link
    np.testing.assert_allclose(m.lower, [-2.5, -np.inf])
    np.testing.assert_allclose(m.upper, [2.5, np.inf])
    np.testing.assert_allclose(m.joint_axis[m.joint_index("elbow")], [0, 1, 0])  # normalised
    np.testing.assert_allclose(m.body_mass, [0, 1.0, 0.8, 0])
    np.testing.assert_allclose(m.body_com[m.body_index("upper")], [0, 0, 0.5])
    assert {g.kind for g in imp.geometry["upper"] + imp.geometry["lower"]} == {"cylinder", "box"}
    assert imp.warnings == []
    _check_fk_matches(DATA / "two_link.urdf")


def test_urdf_from_string_and_bytes_equal_file() -> None:
    text = (DATA / "two_link.urdf").read_text()
    a = load_urdf(DATA / "two_link.urdf")[0]
    for src in (text, text.encode()):
        b = load_urdf(src)[0]
        np.testing.assert_array_equal(a.T_parent_joint, b.T_parent_joint)


def test_hand_computed_pose_of_two_link_urdf() -> None:
    m, _ = load_urdf(DATA / "two_link.urdf")
    kin = forward_kinematics(m, np.array([0.0, 0.0]))
    # shoulder at z=0.1, elbow 1.0 above, tool 0.8 along the rotated lower link's z
    R_elbow = _rz(0.3) @ _ry(-0.2) @ _rx(0.1)
    expected = np.array([0, 0, 1.1]) + R_elbow @ np.array([0, 0, 0.8])
    np.testing.assert_allclose(site_transforms(m, kin)[0][:3, 3], expected, atol=1e-12)


def test_mimic_is_recorded_kept_independent_and_applied() -> None:
    imp = import_urdf(DATA / "mimic_gripper.urdf")
    m = imp.model
    assert m.nq == 2  # the mimic finger is its own DOF
    mim = imp.mimic["right_slide"]
    assert (mim.leader, mim.multiplier, mim.offset) == ("left_slide", 0.5, 0.01)
    assert any("mimics 'left_slide'" in w and "independent DOF" in w for w in imp.warnings)
    assert any("<transmission>" in w for w in imp.warnings) and any("<gazebo>" in w for w in imp.warnings)
    q = apply_mimic(m, imp.mimic, np.array([0.02, 0.0]))
    np.testing.assert_allclose(q, [0.02, 0.02])
    qb = apply_mimic(m, imp.mimic, np.array([[0.04, 0.0], [0.0, 0.0]]))
    np.testing.assert_allclose(qb[:, 1], [0.03, 0.01])


def test_floating_and_planar_joints_are_mapped_with_warnings() -> None:
    imp = import_urdf(DATA / "floating_planar.urdf")
    m = imp.model
    assert m.kind("float").name == "FIXED"
    assert [m.kind(n).name for n in ("slide_plane.u", "slide_plane.v", "slide_plane")] == [
        "PRISMATIC",
        "PRISMATIC",
        "REVOLUTE",
    ]
    text = "\n".join(imp.warnings)
    assert "floating joint 'float' locked" in text and "planar joint 'slide_plane' expanded" in text
    assert ":7:" in text and ":11:" in text  # line numbers
    assert "no lower/upper" in text and "<dynamics>" in text
    # the planar joint moves the puck within the plane normal to its axis (rotated by the origin)
    q = np.zeros(m.nq)
    base = forward_kinematics(m, q).T_world_body[m.body_index("puck")].copy()
    q[m.joint_slice("slide_plane.u")] = 0.3
    q[m.joint_slice("slide_plane.v")] = -0.2
    q[m.joint_slice("slide_plane")] = 0.7
    T = forward_kinematics(m, q).T_world_body[m.body_index("puck")]
    n = base[:3, :3] @ np.array([0, 0, 1.0])
    assert abs(np.dot(T[:3, 3] - base[:3, 3], n)) < 1e-12
    assert np.linalg.norm(T[:3, 3] - base[:3, 3]) == pytest.approx(math.hypot(0.3, 0.2))


def test_root_free_floats_the_base() -> None:
    fixed, _ = load_urdf(DATA / "quadruped.urdf")
    free, _ = load_urdf(DATA / "quadruped.urdf", root_free=True)
    assert free.nq == fixed.nq + 6 and free.kind("trunk_root").name == "FREE"
    assert set(free.site_names) == {"fl_calf", "hr_calf"}
    q = np.zeros(free.nq)
    q[:3] = [1.0, 2.0, 0.5]
    kin = forward_kinematics(free, q)
    np.testing.assert_allclose(kin.T_world_body[0][:3, 3], [1.0, 2.0, 0.5])


def test_named_extra_sites() -> None:
    m, _ = load_urdf(DATA / "two_link.urdf", sites={"elbow_marker": ("upper", [0, 0, 1.0])})
    assert "elbow_marker" in m.site_names
    with pytest.raises(FileFormatError, match="unknown link 'nope'"):
        load_urdf(DATA / "two_link.urdf", sites={"x": ("nope", [0, 0, 0])})


# -- the real robots ----------------------------------------------------------------------------------
@needs_shared
@pytest.mark.parametrize(
    "name, root_free", [("panda", False), ("sawyer", False), ("laikago", False), ("laikago", True)]
)
def test_real_robot_fk_matches_its_urdf_frames(name: str, root_free: bool) -> None:
    if root_free:
        m, _ = load_urdf(SHARED / f"{name}.urdf", root_free=True)
        assert m.nq == 18
        return
    _check_fk_matches(SHARED / f"{name}.urdf", seeds=range(4))


@needs_shared
def test_real_robots_summaries_and_warnings() -> None:
    panda = import_urdf(SHARED / "panda.urdf")
    assert (panda.model.nb, panda.model.nq) == (13, 9)
    assert set(panda.model.site_names) == {"panda_leftfinger", "panda_rightfinger", "panda_grasptarget"}
    assert panda.mimic["panda_finger_joint2"].leader == "panda_finger_joint1"
    np.testing.assert_allclose(
        panda.model.lower[:7], [-2.9671, -1.8326, -2.9671, -3.1416, -2.9671, -0.0873, -2.9671]
    )
    assert panda.model.body_mass[panda.model.body_index("panda_link1")] == pytest.approx(2.7)
    np.testing.assert_allclose(panda.model.body_com[panda.model.body_index("panda_link1")], [0, -0.04, -0.05])
    sawyer = import_urdf(SHARED / "sawyer.urdf")
    assert sawyer.model.nq == 8 and "head_pan" in sawyer.model.joint_names
    assert "right_hand" not in sawyer.model.body_names  # commented out in the file
    laikago = import_urdf(SHARED / "laikago.urdf")
    assert laikago.model.nq == 12 and laikago.model.ns == 4
    assert np.all(np.isinf(laikago.model.lower))  # continuous joints
    for imp in (panda, sawyer, laikago):
        assert all(":" in w for w in imp.warnings)  # every warning names file:line


SHIPPED_PANDA = Path(__file__).parents[2] / "assets" / "robots" / "panda" / "urdf" / "panda.urdf"


def test_shipped_panda_fk_matches_its_urdf_frames_and_the_dh_flange() -> None:
    """The real-robot checks in every clone (the ../shared URDFs stay extra coverage): the
    shipped example-robot-data Panda composes like its file, and its link8 is Franka's DH flange."""
    _check_fk_matches(SHIPPED_PANDA, seeds=range(4))
    urdf, _ = load_urdf(SHIPPED_PANDA)
    dh = presets.panda()
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = dh.random_q(rng)
        qu = np.zeros(urdf.nq)
        qu[:7] = q
        T8 = forward_kinematics(urdf, qu).T_world_body[urdf.body_index("panda_link8")]
        T_flange = site_transforms(dh, forward_kinematics(dh, q))[dh.site_index("flange")]
        np.testing.assert_allclose(T8, T_flange, atol=1e-9)


@needs_shared
def test_panda_urdf_link8_equals_the_dh_preset_flange() -> None:
    urdf, _ = load_urdf(SHARED / "panda.urdf")
    dh = presets.panda()
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = dh.random_q(rng)
        qu = np.zeros(urdf.nq)
        qu[:7] = q
        T8 = forward_kinematics(urdf, qu).T_world_body[urdf.body_index("panda_link8")]
        T_flange = site_transforms(dh, forward_kinematics(dh, q))[dh.site_index("flange")]
        np.testing.assert_allclose(T8, T_flange, atol=1e-9)  # the URDF rounds π/2 to 11 digits


# -- bad files ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "fname, pattern",
    [
        ("unclosed.urdf", r"unclosed.urdf:5: malformed XML"),
        ("entity_bomb.urdf", r"entity_bomb.urdf:3: unsafe XML refused: entity declarations"),
        ("external_entity.urdf", r"external_entity.urdf:2: unsafe XML refused"),
        ("parameter_entity.urdf", r"unsafe XML refused"),
        ("external_dtd.urdf", r"external DTD 'http://example.com/robot.dtd'"),
        ("cycle.urdf", r"cycle.urdf:\d+: the links form a cycle"),
        ("not_robot.urdf", r"root element is <sdf>"),
        ("xacro_macro.urdf.xacro", r"xacro file"),
    ],
)
def test_bad_urdf_files_raise_located_errors(fname: str, pattern: str) -> None:
    with pytest.raises(FileFormatError, match=pattern) as info:
        load_urdf(DATA / "bad" / fname)
    assert "passwd" not in str(info.value) or "file:///etc/passwd" not in str(info.value).replace(fname, "")
    assert "root:" not in str(info.value)  # nothing was read from the external entity


def test_many_problems_are_all_reported_with_lines() -> None:
    with pytest.raises(FileFormatError) as info:
        load_urdf(DATA / "bad" / "many_problems.urdf")
    probs = info.value.problems
    lines = [loc.rsplit(":", 1)[1] for loc, _ in probs]
    assert lines == ["6", "9", "10", "11", "13", "17"]
    text = str(info.value)
    for needle in (
        "duplicate link name 'l1'",
        "finite",
        "expected 3 numbers",
        "exceeds upper",
        "unknown type 'screw'",
        "unknown parent link 'ghost'",
    ):
        assert needle in text


def test_binary_and_non_utf8_and_oversized(tmp_path: Path) -> None:
    b = tmp_path / "bin.urdf"
    b.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR")
    with pytest.raises(FileFormatError, match="binary file"):
        load_urdf(b)
    latin = tmp_path / "latin.urdf"
    latin.write_bytes('<robot name="caf\xe9"><link name="a"/></robot>'.encode("latin-1"))
    with pytest.raises(FileFormatError, match="not UTF-8"):
        load_urdf(latin)
    big = tmp_path / "big.urdf"
    with open(big, "wb") as fh:
        fh.truncate(21 * 1024 * 1024)
    with pytest.raises(FileFormatError, match=r"21.0 MiB; the limit is 20 MiB"):
        load_urdf(big)
    with pytest.raises(FileFormatError, match="not found"):
        load_urdf(tmp_path / "missing.urdf")


def test_a_million_links_is_refused_before_building() -> None:
    n = MAX_BODIES + 1
    text = "<robot name='huge'>" + "<link name='l'/>" * 0 + "".join(f"<link name='l{i}'/>" for i in range(n))
    text += "</robot>"
    with pytest.raises(FileFormatError, match=f"{n} links"):
        load_urdf(text)


def test_errors_are_ikerrors_and_loader_is_pure() -> None:
    m1, _ = load_urdf(DATA / "two_link.urdf")
    with pytest.raises(IkError):
        load_urdf("<robot name='x'><joint name='j' type='revolute'/></robot>")
    m2, _ = load_urdf(DATA / "two_link.urdf")
    np.testing.assert_array_equal(m1.T_parent_joint, m2.T_parent_joint)


def test_root_transform_places_the_robot_fixed_and_free() -> None:
    from ikcore.spatial import make_transform

    T_root = make_transform((0.1, 0.2, 0.5), (np.pi / 2, 0, np.pi / 2))
    plain, _ = load_urdf(DATA / "quadruped.urdf")
    fixed, _ = load_urdf(DATA / "quadruped.urdf", root=T_root)
    free, _ = load_urdf(DATA / "quadruped.urdf", root=T_root, root_free=True)
    q = np.array([0.3, -0.2, 0.5, 0.1])
    T_plain = forward_kinematics(plain, q).T_world_body
    np.testing.assert_allclose(forward_kinematics(fixed, q).T_world_body, T_root @ T_plain, atol=1e-12)
    q_free = np.r_[np.zeros(6), q]
    np.testing.assert_allclose(forward_kinematics(free, q_free).T_world_body, T_root @ T_plain, atol=1e-12)
    q_free[:3] = [1.0, 0.0, 0.0]  # the free joint translates along world axes
    moved = forward_kinematics(free, q_free).T_world_body[0]
    np.testing.assert_allclose(moved[:3, 3], T_root[:3, 3] + [1.0, 0, 0], atol=1e-12)


@needs_shared
def test_laikago_standing_scene_loads_and_is_solvable() -> None:
    from ikcore.io import load_scene
    from ikcore.problem import goal_residuals, stack_goals

    scene = load_scene(DATA / "laikago_standing.json")
    m = scene.model
    assert m.nq == 18 and {f"{leg}_toe" for leg in ("FR", "FL", "RR", "RL")} <= set(m.site_names)
    kin = forward_kinematics(m, m.rest)
    feet = site_transforms(m, kin)[[m.site_index(f"{leg}_toe") for leg in ("FR", "FL", "RR", "RL")]]
    assert np.all(np.abs(feet[:, 2, 3]) < 0.01)  # standing upright on z = 0 (root rpy turns Y-up to Z-up)
    chassis = kin.T_world_body[m.body_index("chassis")]
    assert chassis[2, 3] > 0.4
    problem = scene.problem()
    q = scene.start_q
    for _ in range(100):
        errs, jacs = stack_goals(problem, forward_kinematics(m, q))
        e, J = np.concatenate(errs), np.concatenate(jacs)
        q = q + J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(len(e)), e)
    errs, _ = stack_goals(problem, forward_kinematics(m, q))
    assert max(float(goal_residuals(g, e)[0]) for g, e in zip(problem.goals, errs, strict=True)) < 1e-8


# -- real files' quirks: text before the declaration, unused mesh scales ----------------------------
@pytest.mark.parametrize("prefix", ["\n", "  \n\t", "\r\n\r\n", "\ufeff\n", "\n\ufeff"])
def test_whitespace_or_bom_before_the_xml_declaration_is_accepted(tmp_path: Path, prefix: str) -> None:
    """PyBullet's diff_ring.urdf starts with a newline before ``<?xml``: refused before (expat:
    "XML or text declaration not at start of entity"). Accepted from a file, a str and bytes."""
    text = (DATA / "two_link.urdf").read_text()
    ref = load_urdf(DATA / "two_link.urdf")[0]
    f = tmp_path / "lead.urdf"
    f.write_text(prefix + text, encoding="utf-8")
    for src in (f, prefix + text, (prefix + text).encode()):
        m, warnings = load_urdf(src)
        np.testing.assert_array_equal(m.T_parent_joint, ref.T_parent_joint)
        assert m.body_names == ref.body_names and warnings == []


def test_lines_stay_the_files_own_after_a_late_declaration() -> None:
    text = '\n\n<?xml version="1.0"?>\n<robot name="r">\n  <link name="a"/>\n  <link name="a"/>\n</robot>\n'
    with pytest.raises(FileFormatError, match=r"<urdf string>:6: duplicate link name 'a'"):
        load_urdf(text)
    # a declaration after other content is still malformed XML (only whitespace / BOM may precede)
    with pytest.raises(FileFormatError, match=r":2: malformed XML"):
        load_urdf('<!-- c -->\n<?xml version="1.0"?><robot name="r"><link name="a"/></robot>')


_MESH_ROBOT = """<robot name="m">
  <link name="a"><visual><geometry>{shape}</geometry></visual></link>
  <link name="b"/>
  <joint name="j" type="revolute"><parent link="a"/><child link="b"/><limit lower="-1" upper="1"/></joint>
</robot>"""


@pytest.mark.parametrize(
    "shape, size",
    [
        ('<mesh filename="c.stl" scale="1 1 1 1"/>', (1.0, 1.0, 1.0)),  # racecar_differential.urdf
        ('<mesh filename="c.stl" scale="0.001"/>', (0.001, 0.001, 0.001)),
        ('<mesh filename="c.stl" scale="a b c"/>', (1.0, 1.0, 1.0)),
        ('<mesh filename="c.stl" scale="nan 1 1"/>', (1.0, 1.0, 1.0)),
        ('<mesh filename="c.stl" scale="0.5 2 3"/>', (0.5, 2.0, 3.0)),
        ('<box size="0.1 0.2"/>', None),  # a visual primitive nothing draws: dropped with a warning
        ('<sphere radius="inf"/>', None),
    ],
)
def test_unusable_visual_geometry_warns_and_never_refuses_the_robot(shape: str, size) -> None:
    """A mesh ``scale="1 1 1 1"`` refused the whole robot before ("expected 3 numbers, got 4")
    although meshes are never loaded."""
    imp = import_urdf(_MESH_ROBOT.format(shape=shape))
    assert imp.model.dof_names == ("j",)
    if size is None:
        assert "a" not in imp.geometry
    else:
        assert imp.geometry["a"][0].size == size
    ok = size == (0.001,) * 3 or size == (0.5, 2.0, 3.0)
    assert any("visual geometry only, so the robot loads" in w for w in imp.warnings) != ok
    assert all(w.startswith("<urdf string>:") for w in imp.warnings)


def test_geometry_the_model_uses_is_still_validated() -> None:
    """Only visual shapes became lenient: a joint origin (the model uses it) is still refused."""
    bad = _MESH_ROBOT.format(shape="<sphere radius='0.1'/>").replace("<limit", "<origin xyz='0 0'/><limit")
    with pytest.raises(FileFormatError, match=r"<urdf string>:4: <origin xyz='0 0'>: expected 3 numbers"):
        load_urdf(bad)


# -- the natural end effector ---------------------------------------------------------------------
@pytest.mark.parametrize(
    "fname, expected",
    [
        ("two_link.urdf", "tool"),
        ("quadruped.urdf", "fl_calf"),  # two equal legs: the first
        ("floating_planar.urdf", "puck"),  # 3 DOF through the planar joint beat the 1-DOF leg
        ("mimic_gripper.urdf", "left"),  # a gripper on its own: its fingers are all that moves
        ("arm_gripper.urdf", "hand"),  # unnamed jaws ignored; the hand beats the camera frame
    ],
)
def test_natural_end_effector_of_the_projects_urdfs(fname: str, expected: str) -> None:
    imp = import_urdf(DATA / fname)
    assert imp.end_effector == expected
    assert natural_end_effector(imp.model) == expected  # the model alone gives the same answer


def test_a_hand_without_a_frame_gets_a_site_and_fingers_are_never_chosen() -> None:
    imp = import_urdf(DATA / "arm_gripper.urdf")
    m = imp.model
    assert m.site_names == ("left_pad", "right_pad", "wrist_camera_optical", "hand")
    assert m.site_body[m.site_index("hand")] == m.body_index("hand")
    np.testing.assert_array_equal(m.T_body_site[m.site_index("hand")], np.eye(4))
    # with the jaws renamed into a different kind, they are no longer jaws: the pad (7 DOF) wins
    text = (
        (DATA / "arm_gripper.urdf")
        .read_text()
        .replace('<joint name="right_slide" type="prismatic">', '<joint name="right_slide" type="revolute">')
    )
    other = import_urdf(text)
    assert other.end_effector == "left_pad" and "hand" not in other.model.site_names
    # a joint named like a finger is a finger whatever its structure
    named = import_urdf(text.replace('"left_slide"', '"left_finger"'))
    assert named.end_effector == "right_pad"  # right_slide (revolute, unnamed) is now the only jaw-free tip


@needs_shared
@pytest.mark.parametrize(
    "name, expected",
    [("panda", "panda_grasptarget"), ("sawyer", "right_l6"), ("laikago", "FR_lower_leg")],
)
def test_natural_end_effector_of_real_robots(name: str, expected: str) -> None:
    """The Panda's default goal sat on ``panda_leftfinger`` before (the site moved by most joints:
    7 arm joints + the finger's)."""
    for root_free in (False, True):
        imp = import_urdf(SHARED / f"{name}.urdf", root_free=root_free)
        assert imp.end_effector == expected
        assert natural_end_effector(imp.model) == expected
    assert set(import_urdf(SHARED / "panda.urdf").model.site_names) == {
        "panda_leftfinger",
        "panda_rightfinger",
        "panda_grasptarget",
    }  # the TCP exists, so no site is added at the hand
