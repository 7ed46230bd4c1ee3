"""Peer benchmark (``ikplay bench peers``): the same Panda targets through ikcore and its peers.

One run, one robot description, one judge. The robot is the Franka Panda's URDF (ikcore loads it
with :func:`ikcore.io.open_file`; the peers load a copy with the ``<visual>`` / ``<collision>``
elements removed, since they would look for the meshes); the end effector is its
grasp frame (``panda_hand_tcp``; ``panda_grasptarget`` in other copies). Targets are full poses T (4×4) from the forward kinematics of random
in-limit configurations of the seven arm joints (fixed seeds), so every one is reachable; every
solver starts from the Panda's "ready" pose.

Peers, each used when installed (``pip install ikplay[peers]``; missing ones get a row saying
so):

* ``rtb ik_LM`` — roboticstoolbox-python's C++ Levenberg–Marquardt (``ETS.ik_LM``, its defaults
  but the tolerance (see :data:`TOL_RTB`), joint limits on);
* ``ikpy`` — ``Chain.inverse_kinematics_frame`` (scipy's optimiser, orientation "all");
* ``pinocchio CLIK`` — the closed-loop IK of pinocchio's documentation (damped least squares on
  the frame's log error, step 0.1, at most 1,000 iterations, tolerance 1e-4), a Python loop
  over pinocchio's C++ kinematics.

Success is judged by ikcore's own FK of the returned joints, the same for every solver: position
error ≤ 1e-4 m and rotation error ≤ 1e-3 rad (``success %``), and the joints within the URDF's
limits as well (``in-limits %``). Times are per call, as a user calls it: ikcore's include
building the goal and the problem. ``× ikcore`` is the peer's median over ikcore's (above 1:
ikcore is faster); ``p95 cpu ms`` is the p95 of the process's CPU time over the same calls (a
busy machine's time slices taken by other processes count in the wall-clock p95 only). Tracking rows follow a smooth joint-space path, each solve starting from the
previous answer; ``jumps`` counts steps where a joint moved more than 0.5 rad.
"""

from __future__ import annotations

import importlib.metadata
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from defusedxml import ElementTree as SafeET

from .. import forward_kinematics, site_transforms
from ..problem import Problem, pose_goal
from ..resources import shipped_dir
from ..solvers import LMParams, solve, solve_batch
from ..spatial import rotation_error
from .solvers import PANDA_READY, _track_path

ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
END_FRAMES = ("panda_hand_tcp", "panda_grasptarget")
"""the grasp frame's name: example-robot-data's Panda (shipped) calls it ``panda_hand_tcp``, the
pybullet one ``panda_grasptarget``; the first the URDF has is the end frame of every solver."""
POS_TOL = 1e-4
"""m: the largest position error a success may have."""
ROT_TOL = 1e-3
"""rad: the largest rotation error (angle of R_goal Rᵀ) a success may have."""
TOL_RTB = 1e-10
"""rtb's stopping test is E = ½ eᵀe < tol with e = (position m, rotation rad): its default 1e-6
stops at |e| ≈ 1.4e-3, looser than the judge's 1e-4 m; 1e-10 stops at |e| ≈ 1.4e-5."""
JUMP = 0.5
"""rad: a tracking step where any joint moves more than this counts as a jump."""

Solver = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""(T_goal (4, 4), q_start (7,)) -> q (7,) for the seven arm joints."""


def default_urdf() -> Path:
    """The Panda URDF the benchmark uses: the one the project ships (``assets/robots/panda/urdf``)."""
    folder = shipped_dir("assets") / "robots" / "panda" / "urdf"
    found = sorted(folder.glob("*.urdf")) if folder.is_dir() else []
    if not found:
        raise FileNotFoundError(f"no Panda URDF in {folder}: pass one with `ikplay bench peers --urdf PATH`")
    return found[0]


def bare_urdf(src: Path, out_dir: Path) -> Path:
    """A copy of ``src`` without ``<visual>`` and ``<collision>`` elements (the kinematics only)."""
    import xml.etree.ElementTree as ET  # writing only; the input is parsed by defusedxml

    root = SafeET.parse(str(src)).getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    out = out_dir / f"{src.stem}.bare.urdf"
    ET.ElementTree(root).write(out, encoding="unicode")
    return out


class Judge:
    """ikcore's FK verdict on a peer's answer, the same for every solver.

    ``q_arm`` (7,) holds the arm joints in :data:`ARM_JOINTS` order; the model's other DOF
    (the fingers) stay at their rest values.
    """

    def __init__(self, model: Any) -> None:
        self.model = model
        self.site_name = next((n for n in END_FRAMES if n in model.site_names), END_FRAMES[0])
        if self.site_name not in model.site_names:
            raise ValueError(
                f"the URDF has none of the grasp frames {END_FRAMES}; its sites: {model.site_names}"
            )
        self.site = model.site_names.index(self.site_name)
        self.arm = np.array([model.dof_names.index(n) for n in ARM_JOINTS])

    def full_q(self, q_arm: np.ndarray) -> np.ndarray:
        """The model's q (nq,) with the arm joints set to ``q_arm``."""
        q = np.array(self.model.rest, dtype=float)
        q[self.arm] = q_arm
        return q

    def pose(self, q_arm: np.ndarray) -> np.ndarray:
        """T_world_site (4, 4) at ``q_arm``."""
        return site_transforms(self.model, forward_kinematics(self.model, self.full_q(q_arm)), [self.site])[0]

    def __call__(self, q_arm: np.ndarray, T_goal: np.ndarray) -> tuple[bool, bool]:
        """(reached within 1e-4 m / 1e-3 rad, reached and within the joint limits)."""
        q_arm = np.asarray(q_arm, dtype=float)
        if q_arm.shape != (7,) or not np.all(np.isfinite(q_arm)):
            return False, False
        T = self.pose(q_arm)
        reached = bool(
            np.linalg.norm(T[:3, 3] - T_goal[:3, 3]) <= POS_TOL
            and np.linalg.norm(rotation_error(T_goal[:3, :3], T[:3, :3])) <= ROT_TOL
        )
        return reached, reached and bool(self.model.within_limits(self.full_q(q_arm), tol=1e-6))


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return ""


def _ikcore(scene: Any, judge: Judge) -> Solver:
    params = LMParams(restarts=100)
    site = judge.site_name
    base = Problem(scene.model, (pose_goal(site, np.eye(4)),))

    def run(T: np.ndarray, q0: np.ndarray) -> np.ndarray:
        problem = base.with_goals((pose_goal(site, T),))
        return solve(problem, judge.full_q(q0), params).q[judge.arm]

    return run


def chain_elements(urdf: Path, end: str) -> list[str]:
    """[root link, joint, link, …, ``end``]: the URDF's elements from its root to ``end``."""
    root = SafeET.parse(str(urdf)).getroot()
    parent = {
        j.find("child").get("link"): (j.get("name"), j.find("parent").get("link")) for j in root.iter("joint")
    }
    out = [end]
    while out[-1] in parent:
        joint, link = parent[out[-1]]
        out += [joint, link]
    return out[::-1]


def _rtb(bare: Path, end: str) -> Solver:
    from roboticstoolbox.models.URDF.URDFRobot import URDF_read  # type: ignore[import-not-found]
    from roboticstoolbox.robot.Robot import Robot  # type: ignore[import-not-found]

    read = URDF_read(str(bare))  # (links, name, ...): the tail differs between versions
    ets = Robot(read[0], name=read[1]).ets(end=end)

    def run(T: np.ndarray, q0: np.ndarray) -> np.ndarray:
        # fresh contiguous arrays: the C++ binding refuses broadcast / read-only views
        sol = ets.ik_LM(
            np.array(T, dtype=float), q0=np.array(q0, dtype=float), tol=TOL_RTB, joint_limits=True
        )
        return np.asarray(sol[0], dtype=float)

    return run


def _ikpy(bare: Path, end: str) -> Solver:
    from ikpy.chain import Chain  # type: ignore[import-not-found]

    names = chain_elements(bare, end)
    probe = Chain.from_urdf_file(str(bare), base_elements=names)
    mask = np.array([link.joint_type == "revolute" for link in probe.links])
    chain = Chain.from_urdf_file(str(bare), base_elements=names, active_links_mask=mask.tolist())

    def run(T: np.ndarray, q0: np.ndarray) -> np.ndarray:
        full = np.zeros(len(chain.links))
        full[mask] = q0
        return np.asarray(chain.inverse_kinematics_frame(T, initial_position=full, orientation_mode="all"))[
            mask
        ]

    return run


def _pinocchio(bare: Path, end: str) -> Solver:
    import pinocchio as pin  # type: ignore[import-not-found]

    full = pin.buildModelFromUrdf(str(bare))
    fingers = [full.getJointId(n) for n in full.names if n.startswith("panda_finger")]
    model = pin.buildReducedModel(full, fingers, pin.neutral(full))
    data = model.createData()
    frame = model.getFrameId(end)
    eps, it_max, dt, damp = 1e-4, 1000, 1e-1, 1e-12

    def run(T: np.ndarray, q0: np.ndarray) -> np.ndarray:
        goal = pin.SE3(T[:3, :3].copy(), T[:3, 3].copy())
        q = q0.copy()
        for _ in range(it_max):
            pin.framesForwardKinematics(model, data, q)
            err = pin.log(data.oMf[frame].actInv(goal)).vector
            if np.linalg.norm(err) < eps:
                break
            J = pin.computeFrameJacobian(model, data, q, frame)
            v = J.T @ np.linalg.solve(J @ J.T + damp * np.eye(6), err)
            q = pin.integrate(model, q, v * dt)
        return q

    return run


#: peer name -> (distribution for the version, builder(bare URDF, end frame) -> solver)
PEERS: dict[str, tuple[str, Callable[[Path, str], Solver]]] = {
    "rtb ik_LM": ("roboticstoolbox-python", _rtb),
    "ikpy": ("ikpy", _ikpy),
    "pinocchio CLIK": ("pin", _pinocchio),
}


def _measure(solver: Solver, judge: Judge, targets: np.ndarray, starts: np.ndarray, chain: bool) -> dict:
    """Time ``solver`` on each target; ``chain`` starts each solve from the previous answer."""
    ok, inl, times, cpu = [], [], [], []
    jumps = 0
    q = starts[0]
    for i, T in enumerate(targets):
        q0 = q if chain else starts[i]
        c0 = time.process_time()
        t0 = time.perf_counter()
        q = solver(T, q0)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        reached, inside = judge(q, T)
        ok.append(reached)
        inl.append(inside)
        if chain and np.shape(q) == (7,) and np.abs(np.asarray(q) - q0).max() > JUMP:
            jumps += 1
    t = np.asarray(times) * 1e3
    return {
        "n": len(targets),
        "success %": 100.0 * float(np.mean(ok)),
        "in-limits %": 100.0 * float(np.mean(inl)),
        "median ms": float(np.median(t)),
        "p95 ms": float(np.percentile(t, 95)),
        "p95 cpu ms": float(np.percentile(np.asarray(cpu) * 1e3, 95)),
        "jumps": jumps if chain else "",
        "solves/s": round(1e3 / float(np.mean(t))),
    }


def run(quick: bool = False, urdf: str | Path | None = None) -> list[dict]:
    """Every row: ikcore and each installed peer, from home and tracking, plus ikcore batched."""
    from ..io import open_file

    path = Path(urdf) if urdf else default_urdf()
    scene = open_file(path)
    judge = Judge(scene.model)
    n_home = 100 if quick else 1000
    n_track = 100 if quick else 600
    slow_share = 5  # ikpy and the pinocchio loop are 10-100× slower: a fifth of the targets

    rng = np.random.default_rng(11)
    arm_lo, arm_hi = scene.model.lower[judge.arm], scene.model.upper[judge.arm]
    Q = rng.uniform(arm_lo, arm_hi, (n_home, 7))
    targets = np.stack([judge.pose(q) for q in Q])
    home = np.broadcast_to(PANDA_READY, (n_home, 7))
    path_q = _track_path(_ArmLimits(arm_lo, arm_hi), np.random.default_rng(12), n_track, PANDA_READY, amp=0.3)
    track_targets = np.stack([judge.pose(q) for q in path_q])

    rows: list[dict] = []
    solvers: list[tuple[str, str, Solver | None, str]] = [
        ("ikcore lm", _version("ikplay"), _ikcore(scene, judge), "")
    ]
    with tempfile.TemporaryDirectory() as tmp:
        bare = bare_urdf(path, Path(tmp))
        for name, (dist, build) in PEERS.items():
            version = _version(dist)
            if not version:
                solvers.append((name, "", None, f"not installed (pip install {dist})"))
                continue
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    solvers.append((name, version, build(bare, judge.site_name), ""))
            except Exception as exc:  # a peer that cannot load the URDF is reported, not fatal
                solvers.append((name, version, None, f"could not load the URDF: {exc}"[:120]))
    ref: dict[str, float] = {}
    for name, version, solver, note in solvers:
        for mode, T, starts, chain in (
            ("home", targets, home, False),
            ("track", track_targets, path_q, True),
        ):
            row: dict = {"solver": name, "version": version, "start": mode}
            if solver is None:
                rows.append({**row, "note": note})
                continue
            k = len(T) if name in ("ikcore lm", "rtb ik_LM") else max(10, len(T) // slow_share)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                row.update(_measure(solver, judge, T[:k], starts[:k], chain))
            if name == "ikcore lm":
                ref[mode] = row["median ms"]
            row["× ikcore"] = round(row["median ms"] / ref[mode], 2) if ref.get(mode) else ""
            rows.append({**row, "note": note})
    rows.append(_batch(scene, judge, targets))
    return rows


class _ArmLimits:
    """The seven arm joints' limits in the shape :func:`ikcore.benchmarks.solvers._track_path` reads."""

    def __init__(self, lower: np.ndarray, upper: np.ndarray) -> None:
        self.lower, self.upper, self.nq = lower, upper, len(lower)


def _batch(scene: Any, judge: Judge, targets: np.ndarray) -> dict:
    """ikcore's batched LM on the same home targets (one solve_batch call; judged the same way)."""
    problem = Problem(scene.model, (pose_goal(judge.site_name, targets[0]),))
    Q0 = np.broadcast_to(judge.full_q(PANDA_READY), (len(targets), scene.model.nq))
    t0 = time.perf_counter()
    r = solve_batch(problem, Q0, targets, LMParams(restarts=50))
    dt = time.perf_counter() - t0
    verdicts = [judge(q[judge.arm], T) for q, T in zip(r.q, targets, strict=True)]
    return {
        "solver": "ikcore lm (batch)",
        "version": _version("ikplay"),
        "start": "home",
        "n": len(targets),
        "success %": 100.0 * float(np.mean([v[0] for v in verdicts])),
        "in-limits %": 100.0 * float(np.mean([v[1] for v in verdicts])),
        "median ms": 1e3 * dt / len(targets),
        "solves/s": round(len(targets) / dt),
        "note": "one solve_batch call; median ms = wall time / n",
    }
