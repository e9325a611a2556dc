"""Speed benchmarks of fpik_pin: one command, writes benchmarks/RESULTS.md.

    python benchmarks/run.py [--quick] [--quiet] [--skip-paper] [--out PATH]

1. Per-iteration cost of every solver in ``track`` (paper arm, panda, ur5: a plain 6-joint
   arm, kinova: continuous joints, so100: 5 joints) divided by the cost of the bare Pinocchio calls that iteration needs, measured in
   the same process: the exact
   model's FK + frame placement (the measurement) and the nominal model's frame Jacobian
   (``computeFrameJacobian``, which includes its FK). Also the FPI's readable numpy
   reference, and many runs together (lockstep, process pool).
2. The wall time of ``fpik paper`` (``--quick`` runs ``fpik paper --quick``).
3. Point IK on exact models, TRAC-IK's protocol: random reachable targets (FK of uniform
   samples within the joint limits), seed at the middle of the joint ranges, success within
   1e-5 m and 1e-5 rad per axis and within 1 mm / 0.01 rad per axis; our solvers (with random
   restarts) and the peers installed by the ``bench`` extra; on panda, ur5, xarm7, talos_arm
   and z1.
4. A Monte-Carlo sweep through ``track_batch`` on a process pool and a dask LocalCluster
   against one-process lockstep (``benchmarks/sweep.py``).

Every number is a ratio or a time measured here; no test asserts a time.
"""

from __future__ import annotations

import argparse
import datetime as dt
import math
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import linalg  # benchmarks/linalg.py, part 1c (the script's folder is on sys.path)
import numpy as np
import pinocchio as pin
import sweep  # benchmarks/sweep.py, part 4

import fpik_pin as fp
from fpik_pin.batch import TrackTask, run_chunk, track_batch
from fpik_pin.experiments.machine import load_average, machine, versions
from fpik_pin.perturb import perturbed_twin
from fpik_pin.progress import progress_bar
from fpik_pin.robot.buffers import configuration_map
from fpik_pin.solvers.base import Solver
from fpik_pin.solvers.fpi import AbstractRadiusWarning, ReferenceFPISolver
from fpik_pin.tracking import fast

HERE = Path(__file__).resolve().parent
Q0_PAPER = np.array([0.0, 0.3, -0.5, 0.4, 0.2, -0.3, 0.5, 0.4])
STRICT = (1e-5, 1e-5)  # [m], [rad] per axis
LOOSE = (1e-3, 1e-2)


def _bar(iterable, quiet: bool, **kw):
    return progress_bar(iterable, enabled=not quiet, leave=False, **kw)


# ----------------------------------------------------------------------------- references
def clik_example(robot: fp.Robot, target: np.ndarray, q0: np.ndarray, tol, max_iter=1000):
    """Pinocchio's inverse-kinematics example algorithm (CLIK), written from its description.

    Error: the 6-D log of the frame's placement relative to the target, in the frame; step:
    damped pseudo-inverse of the log-corrected frame Jacobian, v = -Jᵀ (J Jᵀ + λI)⁻¹ e;
    integrate q ← q ⊕ v·DT, with the documented DT = 0.1, λ = 1e-12.
    """
    model, data, fid = robot.model, robot.model.createData(), robot._fid
    oMdes = fp.pose.to_se3(target)
    q = robot.pinocchio_configuration(q0)
    DT, damp = 1e-1, 1e-12
    for it in range(max_iter):
        pin.forwardKinematics(model, data, q)
        oMf = pin.updateFramePlacement(model, data, fid)
        if _per_axis_ok(oMf.rotation, oMf.translation, oMdes, tol):
            return _joint_values(robot, q), it
        dMf = oMdes.actInv(oMf)
        err = pin.log6(dMf).vector
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)
        J = pin.Jlog6(dMf) @ J
        v = -J.T @ np.linalg.solve(J @ J.T + damp * np.eye(6), err)
        q = pin.integrate(model, q, v * DT)
    return _joint_values(robot, q), max_iter


def _joint_values(robot: fp.Robot, qp: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration back to the robot's q (a continuous joint's angle from cos, sin)."""
    out = np.empty(robot.nq)
    for j, at in enumerate(configuration_map(robot.model)):
        out[j] = qp[at] if at >= 0 else np.arctan2(qp[-at], qp[-1 - at])
    return out


def _per_axis_ok(R, p, oMdes, tol) -> bool:
    dp = np.abs(p - oMdes.translation)
    dr = np.abs(pin.log3(oMdes.rotation.T @ R))
    return bool(dp.max() <= tol[0] and dr.max() <= tol[1])


def per_axis_error(robot: fp.Robot, q: np.ndarray, target: np.ndarray) -> tuple[float, float]:
    """Largest per-axis position [m] and rotation [rad] error (rotation vector of R_tᵀR)."""
    x = robot.pose12(q)
    dp = np.abs(x[9:] - target[9:]).max()
    dr = np.abs(pin.log3(target[:9].reshape(3, 3).T @ x[:9].reshape(3, 3))).max()
    return float(dp), float(dr)


# ----------------------------------------------------------------------------- part 1
def bare_cost(nominal: fp.Robot, exact: fp.Robot, q: np.ndarray, n: int) -> float:
    mn, dn, fn = nominal.model, nominal.model.createData(), nominal._fid
    me, de, fe = exact.model, exact.model.createData(), exact._fid
    # Pinocchio's configurations (a continuous joint as cos, sin): what each model reads.
    qn, qe = nominal.pinocchio_configuration(q), exact.pinocchio_configuration(q)
    fk, ufp, cfj, lwa = (
        pin.forwardKinematics,
        pin.updateFramePlacement,
        pin.computeFrameJacobian,
        pin.LOCAL_WORLD_ALIGNED,
    )
    t0 = time.perf_counter()
    for _ in range(n):
        fk(me, de, qe)
        ufp(me, de, fe)
        cfj(mn, dn, qn, fn, lwa)
    return (time.perf_counter() - t0) / n


def _trajectory(robot: fp.Robot, q0: np.ndarray, points: int, rate: float) -> np.ndarray:
    qs = np.tile(q0, (points, 1))
    qs[:, 0] += rate * np.arange(points)
    qs[:, 1] += 0.5 * rate * np.arange(points)
    return np.array([robot.pose12(q) for q in qs])


def _setups(quick: bool):
    points = 60 if quick else 300
    nominal, exact = fp.paper_arm("nominal"), fp.paper_arm("exact")
    panda = fp.Robot.from_example_robot_data("panda")
    twin, _ = perturbed_twin(panda, np.random.default_rng(0))
    qp = panda.middle_configuration()
    ur5 = fp.Robot.from_example_robot_data("ur5")  # 6 joints: σ_min under ε = 0.1 throughout
    ur5_twin, _ = perturbed_twin(ur5, np.random.default_rng(0))
    qu = ur5.middle_configuration() + 0.3  # the middle (q = 0) is singular
    kinova = fp.load_robot("kinova")  # three continuous joints
    kinova_twin, _ = perturbed_twin(kinova, np.random.default_rng(0))
    qk = kinova.middle_configuration() + 0.3  # the middle itself is singular
    so100 = fp.load_robot("so100")  # 5 joints: a tall task system (kernels/narrow.py)
    so100_twin, _ = perturbed_twin(so100, np.random.default_rng(0))
    qs = so100.middle_configuration() + 0.2
    return {
        "paper arm (8 DoF)": (
            nominal,
            exact,
            _trajectory(nominal, Q0_PAPER, points, 1e-3),
            Q0_PAPER,
            1.0,
        ),
        "panda (7 DoF, perturbed twin)": (
            panda,
            twin,
            _trajectory(panda, qp, points, 1e-3),
            qp,
            200.0,
        ),
        "ur5 (6 DoF, perturbed twin)": (
            ur5,
            ur5_twin,
            _trajectory(ur5, qu, points, 1e-3),
            qu,
            200.0,
        ),
        "kinova (6 DoF, 3 continuous, perturbed twin)": (
            kinova,
            kinova_twin,
            _trajectory(kinova, qk, points, 1e-3),
            qk,
            200.0,
        ),
        "so100 (5 DoF, perturbed twin)": (
            so100,
            so100_twin,
            _trajectory(so100, qs, points, 1e-3),
            qs,
            200.0,
        ),
    }


def _solver_for(name: str, plant, scale: float) -> Solver:
    if name == "fpi":
        return fp.FPISolver(lambda_a=5e-4 * scale)
    if name == "jt":
        return fp.JacobianTransposeSolver(gain=5e-4 * scale)
    if name == "fpi-reference":  # the readable numpy twin of the compiled FPI
        return ReferenceFPISolver(lambda_a=5e-4 * scale)
    if name == "dls-adaptive":  # DLS's other damping rule: its kernel takes another branch
        return fp.make_solver("dls", plant=plant, adaptive=True)
    return fp.make_solver(name, plant=plant)


#: Runs of one lockstep group in part 1 (one trajectory from nearby starts).
LOCKSTEP_RUNS = 16


def _lockstep_cost(nominal, exact, targets, q0, name, scale) -> float | None:
    """Per run and iteration in a lockstep group of LOCKSTEP_RUNS (None: no compiled twin)."""
    plant = fp.ModelPlant(exact)
    rng = np.random.default_rng(3)
    tasks = [
        TrackTask(nominal, plant, targets, q0 + 1e-3 * rng.standard_normal(q0.size),
                  _solver_for(name, plant, scale))
        for _ in range(LOCKSTEP_RUNS)
    ]  # fmt: skip
    if fast.lockstep_key(tasks[0].prepared()) is None:
        return None
    results = run_chunk(tasks)
    return _loops(results) / sum(r.measurements - 1 for r in results)


def per_iteration(quick: bool, quiet: bool) -> list[tuple]:
    """Per solver: median µs, median ratio in ``track`` and in lockstep, median bare cost.

    Repeats are interleaved (every solver once per round, rounds repeated), and each timing is
    divided by the bare calls timed just before it, so that a load change on this shared
    machine hits every solver alike; the medians over rounds are reported.
    """
    rows = []
    repeats = 2 if quick else 7
    names = [*fp.SOLVERS, "dls-adaptive", "fpi-reference"]
    for label, (nominal, exact, targets, q0, scale) in _setups(quick).items():
        times: dict[str, list] = {name: [] for name in names}
        for _ in _bar(range(repeats), quiet, desc=f"per-iteration {label}"):
            for name in names:
                bare = bare_cost(nominal, exact, q0, 20000 if not quick else 4000)
                plant = fp.ModelPlant(exact)
                res = fp.track(nominal, plant, targets, q0, _solver_for(name, plant, scale))
                t = res.wall_time / (res.measurements - 1)
                lock = _lockstep_cost(nominal, exact, targets, q0, name, scale)
                times[name].append((t, t / bare, None if lock is None else lock / bare, bare))
        for name, runs in times.items():
            t, ratio, lock, bare = zip(*runs, strict=True)
            lk = None if lock[0] is None else float(np.median(lock))
            rows.append((label, name, float(np.median(t)), float(np.median(ratio)), lk,
                         float(np.median(bare))))  # fmt: skip
    return rows


def many_runs(quick: bool, quiet: bool) -> list[tuple]:
    """Per-trajectory per-iteration cost of FPI Monte-Carlo runs over perturbed twins."""
    nominal = fp.paper_arm("nominal")
    targets = _trajectory(nominal, Q0_PAPER, 40 if quick else 150, 1e-3)
    rng = np.random.default_rng(1)
    sizes = (8, 32) if quick else (8, 64)
    twins = [perturbed_twin(nominal, rng)[0] for _ in range(max(sizes))]
    rows = []
    bare = min(bare_cost(nominal, twins[0], Q0_PAPER, 20000) for _ in range(3))
    for B in _bar(sizes, quiet, desc="many runs"):
        tasks = [TrackTask(nominal, fp.ModelPlant(t), targets, Q0_PAPER) for t in twins[:B]]
        its = B * sum(fp.PAPER_SCHEDULE(k) for k in range(len(targets)))
        # Iteration loops only (TrackResult.wall_time, as in part 1), and whole calls.
        serial = min(_loops(_serial_runs(tasks)) for _ in range(2)) / its
        lock_loop, lock_call = math.inf, math.inf
        for _ in range(3):
            t0 = time.perf_counter()
            results = run_chunk(tasks)
            lock_call = min(lock_call, time.perf_counter() - t0)
            lock_loop = min(lock_loop, _loops(results))
        pool = _timed(track_batch, tasks) / its
        rows.append((B, serial / bare, lock_loop / its / bare, lock_call / its / bare,
                     pool / bare, bare))  # fmt: skip
    return rows


def _serial_runs(tasks: list[TrackTask]) -> list[fp.TrackResult]:
    return [t.run() for t in tasks]


def _loops(results: list[fp.TrackResult]) -> float:
    """The time spent in the runs' iteration loops (a lockstep group's, shared out)."""
    return sum(r.wall_time for r in results)


def _timed(fn: Callable[..., object], *args: object) -> float:
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0


# ----------------------------------------------------------------------------- part 2
def paper_wall_time(quick: bool) -> tuple[str, float | None, str]:
    fpik = shutil.which("fpik") or str(Path(sys.executable).with_name("fpik"))
    probe = subprocess.run([fpik, "paper", "--help"], capture_output=True, text=True)
    if probe.returncode != 0:
        return "fpik paper", None, "TODO: `fpik paper --help` failed; not measured"
    with tempfile.TemporaryDirectory() as out:
        cmd = [fpik, "paper", "--out", out, "--quiet", "--no-html"] + (["--quick"] if quick else [])
        t0 = time.perf_counter()
        run = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
    shown = "fpik paper --out DIR --quiet --no-html" + (" --quick" if quick else "")
    note = "ok" if run.returncode == 0 else f"exit {run.returncode}: {run.stderr[-200:]}"
    return shown, wall, note


# ----------------------------------------------------------------------------- part 3
#: Point IK's settings, the same for every arm (docs/speed.md): DLS with its default damping,
#: unclamped steps with converged revolute joints turned into the limits ("wrap"), starts of
#: at most 40 iterations that end after 8 without a 1 % gain, restarts within the limits
#: for at most BUDGET seconds per target.
POINT_IK = dict(joint_limits="wrap", max_iter=40, patience=8, restarts=10_000)
TIMEOUT = 0.005  # [s], TRAC-IK's setting below
#: Our time budget [s]: a hard target gets more restarts than TRAC-IK's timeout allows (it
#: moves the success rate, not the median or the p95 while fewer than 5 % need it).
BUDGET = 0.05


def _ours(name: str, robot: fp.Robot, tol):
    plant = fp.ModelPlant(robot)
    factories = {
        "fpik dls": lambda: fp.DampedLeastSquaresSolver(),
        "fpik pinv": lambda: fp.PseudoinverseSolver(),
        "fpik fpi-krylov": lambda: fp.KrylovFPISolver(),
    }
    if name == "fpik fpi (paper method)":
        point = fp.PointIK(robot, plant, fp.FPISolver(lambda_a=0.1, R_a="auto"),
                           tol_position=tol[0], tol_orientation=tol[1], max_iter=2000)  # fmt: skip
    else:
        point = fp.PointIK(
            robot, plant, factories[name](), rng=np.random.default_rng(5),
            tol_position=tol[0], tol_orientation=tol[1], time_budget=BUDGET, **POINT_IK,
        )  # fmt: skip

    def run(target, seed):
        # The tolerances are Euclidean / geodesic: tol per axis is implied by them.
        return point.solve(target, seed)[0].q

    return run


def _tracik(robot: fp.Robot, urdf: str, base: str, tol):
    import pytracik

    solver = pytracik.TRAC_IK(base, robot.frame, urdf, 0.005, tol[0], pytracik.SolveType.Speed)
    # The binding's limit getters return zeros here: give it the URDF limits explicitly.
    pytracik.set_joint_limits(solver, list(robot.lower), list(robot.upper))

    def run(target, seed):
        quat = fp.pose.to_quaternion(target)  # x, y, z, w: the binding's order
        out = pytracik.ik(solver, seed, *target[9:], *quat)
        return np.asarray(out[1:]) if len(out) > robot.nq else seed

    return run


def _from_pinocchio(model, qp: np.ndarray) -> np.ndarray:
    """Pinocchio's q of a chain model in fpik's layout (a continuous joint's angle from its cos, sin)."""
    q = np.empty(model.nv)
    for joint in model.joints[1:]:
        if joint.nq == 2:
            q[joint.idx_v] = math.atan2(qp[joint.idx_q + 1], qp[joint.idx_q])
        else:
            q[joint.idx_v] = qp[joint.idx_q]
    return q


def _pink(robot: fp.Robot, tol):
    import pink
    import pink.exceptions

    model = robot.model

    def run(target, seed):
        # pink works in Pinocchio's q: a continuous joint is (cos, sin) there.
        config = pink.Configuration(model, model.createData(), robot.pinocchio_configuration(seed))
        task = pink.tasks.FrameTask(robot.frame, position_cost=1.0, orientation_cost=1.0)
        task.set_target(fp.pose.to_se3(target))
        for _ in range(200):
            oMf = config.get_transform_frame_to_world(robot.frame)
            if _per_axis_ok(oMf.rotation, oMf.translation, task.transform_target_to_world, tol):
                break
            try:
                v = pink.solve_ik(config, [task], 1.0, solver="daqp", safety_break=False)
            except pink.exceptions.NoSolutionFound:
                break  # the QP has no solution within the limits from here: a failure
            config.integrate_inplace(v, 1.0)
        return _from_pinocchio(model, config.q)

    return run


def _ikpy(robot: fp.Robot, urdf_path: str, base: str):
    import ikpy.chain
    import ikpy.link

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the parse marks every link active at first
        full = ikpy.chain.Chain.from_urdf_file(urdf_path, base_elements=[base])
    names = [link.name for link in full.links]
    joints = robot.joint_names
    last = max(names.index(j) for j in joints)
    links = full.links[: last + 1]
    mask = [link.name in joints for link in links]
    chain = ikpy.chain.Chain(links, active_links_mask=mask)
    cols = [i for i, m in enumerate(mask) if m]
    # ikpy's chain ends at the last joint's link; our frame is a fixed offset from it.
    q = robot.middle_configuration()
    full_q = np.zeros(len(links))
    full_q[cols] = q
    tip = chain.forward_kinematics(full_q)
    offset = np.linalg.inv(robot.placement(q).homogeneous) @ tip

    def run(target, seed):
        init = np.zeros(len(links))
        init[cols] = seed
        goal = fp.pose.to_se3(target).homogeneous @ offset
        sol = chain.inverse_kinematics_frame(goal, initial_position=init, orientation_mode="all")
        return np.asarray(sol)[cols]

    return run


#: The arms of part 3: two of TRAC-IK's usual ones; xarm7, which this benchmark had not used
#: while the settings above were chosen (checked on it only in the final runs); talos_arm and
#: z1, which it had never used before this round (the settings unchanged); ur3 (until
#: 2026-12-15 the catalog's "ur3" was a UR5: example-robot-data maps the name to its UR5
#: loader); kinova (three continuous joints) and so100 (5 joints), new on 2026-12-15 with
#: the settings unchanged.
IK_ARMS = ("panda", "ur5", "xarm7", "talos_arm", "z1", "ur3", "kinova", "so100")
#: The row judged against issue 18's point-IK goals: the library's and the CLI's default point
#: IK. (The issue quoted `dls`; with fixed damping it cannot reach 1e-5 near a singular pose
#: in 40 iterations from any start: 0.2 % of random targets on panda and ur5 fail after 2000
#: restarts, none with `pinv`.)
JUDGED = "fpik pinv + restarts"


def point_ik(quick: bool, quiet: bool, arms: tuple[str, ...] = IK_ARMS) -> list[tuple]:
    n_targets = 50 if quick else 1000
    rows = []
    for name in arms:
        robot = fp.Robot.from_example_robot_data(name)
        path, _ = fp.catalog.example_robot_data_urdf(name)
        urdf = Path(path).read_text()
        base = robot.model.frames[1].name
        rng = np.random.default_rng(2026)
        targets = [robot.pose12(robot.random_configuration(rng)) for _ in range(n_targets)]
        seed = robot.middle_configuration()
        for tol_name, tol in (("1e-5 m, 1e-5 rad", STRICT), ("1 mm, 0.01 rad", LOOSE)):
            solvers: dict[str, Callable] = {
                "fpik dls + restarts": _ours("fpik dls", robot, tol),
                "fpik pinv + restarts": _ours("fpik pinv", robot, tol),
                "fpik fpi-krylov + restarts": _ours("fpik fpi-krylov", robot, tol),
                "fpik fpi (paper method)": _ours("fpik fpi (paper method)", robot, tol),
                "Pinocchio CLIK example": lambda t, s, r=robot, tl=tol: clik_example(r, t, s, tl)[
                    0
                ],
            }
            for peer, make, make_args in (
                ("TRAC-IK (pytracik, Speed, 5 ms)", _tracik, (robot, urdf, base, tol)),
                ("pink + daqp", _pink, (robot, tol)),
                ("IKPy", _ikpy, (robot, path, base)),
            ):
                try:
                    solvers[peer] = make(*make_args)
                except Exception as exc:  # a peer that is not installed or cannot load
                    rows.append((name, tol_name, peer, None, None, None, f"skipped: {exc}"))
            # Target by target, every solver in turn (the order rotating): a change of the
            # machine's load then falls on every solver alike, not on whichever ran then.
            labels = list(solvers)
            counts = {label: n_targets if "paper method" not in label else min(n_targets, 200)
                      for label in labels}  # fmt: skip
            ok = dict.fromkeys(labels, 0)
            times: dict[str, list[float]] = {label: [] for label in labels}
            for i, target in enumerate(_bar(targets, quiet, desc=f"{name} {tol_name}")):
                for label in labels[i % len(labels) :] + labels[: i % len(labels)]:
                    if i >= counts[label]:
                        continue
                    t0 = time.perf_counter()
                    q = solvers[label](target, seed.copy())
                    times[label].append(time.perf_counter() - t0)
                    q = robot.check_q(q)
                    dp, dr = per_axis_error(robot, q, target)
                    inside = bool(np.all(q >= robot.lower) and np.all(q <= robot.upper))
                    ok[label] += dp <= tol[0] and dr <= tol[1] and inside
            for label in labels:
                n, t = counts[label], np.array(times[label]) * 1e3
                note = "" if n == n_targets else f"{n} targets"
                rows.append((name, tol_name, label, 100.0 * ok[label] / n, float(np.median(t)),
                             float(np.percentile(t, 95)), note))  # fmt: skip
    return rows


def ik_goals(rows: list[tuple]) -> list[tuple]:
    """Issue 18's point-IK goals per arm at 1e-5: success, median and p95 against TRAC-IK."""
    out = []
    for name in dict.fromkeys(r[0] for r in rows):
        mine = [r for r in rows if r[0] == name and r[1].startswith("1e-5") and
                r[2] == JUDGED]  # fmt: skip
        peer = [r for r in rows if r[0] == name and r[1].startswith("1e-5") and
                r[2].startswith("TRAC-IK") and r[3] is not None]  # fmt: skip
        if not mine or not peer:
            continue
        m, p = mine[0], peer[0]
        out.append((name, m[3], m[4] / p[4], m[5] / p[5]))
    return out


# ----------------------------------------------------------------------------- report
#: Issue 18's per-iteration caps (ratio in ``track``, in lockstep): the FPI's, every other's.
FPI_CAPS = (1.7, 1.7)
CAPS = (3.0, 2.0)
BASELINES = ("fpi-reference",)


def _arm(label: str) -> str:
    return label.split(" (")[0]


def _ratio(v: float) -> str:
    return "no group" if v == math.inf else f"{v:.2f}"


def _goal_met(name: str, ratio: float, lock: float | None) -> bool:
    cap, cap_lock = FPI_CAPS if name == "fpi" else CAPS
    return ratio <= cap and lock is not None and lock <= cap_lock


def iteration_goals(rows: list[tuple]) -> list[tuple[str, str, str]]:
    """Part 1's goal rows (goal, measured, met) over every measured arm and solver.

    The worst solver is taken over all arms; a solver without a lockstep group fails the
    lockstep goal.
    """
    fpi = [r for r in rows if r[1] == "fpi"]
    others = [r for r in rows if r[1] not in ("fpi", *BASELINES)]
    arms = list(dict.fromkeys(r[0] for r in rows))
    out = []
    if fpi:
        text = "; ".join(
            f"{_arm(r[0])} {r[3]:.2f} / " + ("-" if r[4] is None else f"{r[4]:.2f}") for r in fpi
        )
        met = all(_goal_met("fpi", r[3], r[4]) for r in fpi)
        out.append(("FPI ≤ 1.7 in `track` / lockstep", text, "yes" if met else "no"))
    for column, where, cap in ((3, "`track`", CAPS[0]), (4, "lockstep", CAPS[1])):
        if not others:
            break
        value = [math.inf if r[column] is None else r[column] for r in others]
        worst = max(range(len(others)), key=value.__getitem__)
        per_arm = []
        for arm in arms:
            mine = [i for i, r in enumerate(others) if r[0] == arm]
            if mine:
                i = max(mine, key=value.__getitem__)
                per_arm.append(f"{_arm(arm)} {others[i][1]} {_ratio(value[i])}")
        over = [f"{r[1]} {_ratio(v)} ({_arm(r[0])})" for r, v in zip(others, value, strict=True)
                if v > cap]  # fmt: skip
        text = (
            f"worst over {len(arms)} arms: {others[worst][1]} {_ratio(value[worst])} "
            f"({_arm(others[worst][0])}); per arm: " + "; ".join(per_arm)
        )
        met = "yes" if not over else "no: " + ", ".join(over)
        out.append((f"every other solver ≤ {cap:g} in {where}", text, met))
    return out


def write(path: Path, command: str, parts: dict) -> None:
    out = [
        "# fpik_pin speed benchmarks",
        "",
        f"- Date: {dt.datetime.now().astimezone().isoformat(timespec='seconds')}",
        f"- Machine: {machine()}; {versions()}",
        f"- Command: `{command}`",
        "- Load average (1, 5, 15 min) when written: "
        + load_average()
        + " (a shared 2-CPU machine: above ~1, other work competes with the timed runs)",
        "",
        "Ratios are to the bare Pinocchio calls of one iteration, timed in the same process "
        "(minimum over repeats; part 1: medians, see there): FK + frame placement of the exact model (the measurement) and "
        "`computeFrameJacobian` of the nominal model (its FK included). See docs/speed.md.",
        "",
    ]
    if "iter" in parts:
        out += [
            "## Goals of part 1 (issue 18, and issue 13's cost), measured in this run",
            "",
            "| goal | measured here | met |",
            "| --- | --- | --- |",
            *(f"| {goal} | {text} | {met} |" for goal, text, met in iteration_goals(parts["iter"])),
            "",
        ]
    if "iter" in parts:
        out += [
            "## 1. Per-iteration cost in `track` (one trajectory)",
            "",
            "Goals (issue 18): every solver ≤ 3 in `track`, ≤ 2 in lockstep groups; the FPI ≤ 1.7.",
            "Issue 13 asks the same of `secant`. Medians over interleaved rounds (each round "
            "times every solver once), each timing divided by the bare calls timed just before "
            "it.",
            "",
            "| robot | solver | µs / iteration | ratio in `track` | ratio in lockstep "
            f"({LOCKSTEP_RUNS} runs) | goals met | bare [µs] |",
            "| --- | --- | ---: | ---: | ---: | --- | ---: |",
        ]
        for label, name, t, ratio, lock, bare in parts["iter"]:
            lk = "-" if lock is None else f"{lock:.2f}"
            if name in BASELINES:
                met = "(baseline)"
            else:
                met = "yes" if _goal_met(name, ratio, lock) else "no"
            out.append(
                f"| {label} | {name} | {t * 1e6:.2f} | {ratio:.2f} | {lk} | {met} | "
                f"{bare * 1e6:.2f} |"
            )
        out += [
            "",
            "`fpi-reference`: the FPI's readable numpy twin "
            "(`fpik_pin.solvers.fpi.ReferenceFPISolver`: pose Jacobian formed, rotations as "
            "objects), the baseline of the compiled kernel. `dls-adaptive`: `dls` with "
            "`adaptive=True` (the singular-value-dependent damping, another branch of its "
            "kernel).",
            "",
        ]
    if "linalg" in parts:
        out += linalg.report(parts["linalg"])
    if "many" in parts:
        out += [
            "## 1b. Many FPI runs (Monte-Carlo over perturbed twins of the paper arm)",
            "",
            "Per trajectory and iteration, as a ratio to the bare Pinocchio calls:",
            "",
            "| runs | one by one (`track`), loops | lockstep in one process, loops | "
            "lockstep, whole `run_chunk` call | `track_batch`, default process pool "
            "(throughput) | bare [µs] |",
            "| ---: | ---: | ---: | ---: | ---: | ---: |",
        ]
        for B, s, lk, call, pool, bare in parts["many"]:
            out.append(f"| {B} | {s:.2f} | {lk:.2f} | {call:.2f} | {pool:.2f} | {bare * 1e6:.2f} |")
        out += [
            "",
            '"Loops": the time in the iteration loops (`TrackResult.wall_time`, as in part '
            "1). The whole call adds checking the inputs, Pinocchio data for every run and "
            "assembling the results. The pool's figure is wall time over all runs, so it "
            "divides by the number of workers (and includes starting them).",
            "",
        ]
    if "paper" in parts:
        shown, wall, note = parts["paper"]
        out += ["## 2. `fpik paper` wall time", "", f"- Command: `{shown}`"]
        out.append(f"- Wall time: {wall:.1f} s ({note})" if wall is not None else f"- {note}")
        out.append("")
    if "ik" in parts:
        out += [
            "## 3. Point IK on exact models (TRAC-IK's protocol)",
            "",
            "Targets: FK of uniform samples within the joint limits (joints wider than ±π "
            "drawn in ±π); seed: the middle of the joint ranges; success: every position "
            "axis and every component of the rotation vector log(R_tᵀR) within the "
            "tolerance. Our solvers stop on the Euclidean position error and the geodesic "
            "angle being below the same numbers, which implies the per-axis criterion. "
            "Success also needs the returned q within the URDF joint limits. Ours: "
            "`fpik_pin.PointIK` built once per arm (as TRAC-IK's solver object), settings "
            f"{POINT_IK} and a {BUDGET * 1e3:g} ms time budget per target (TRAC-IK: its "
            f"{TIMEOUT * 1e3:g} ms timeout); the paper's FPI: 2000 iterations, no restarts. "
            "Times include each library's Python call overhead.",
            "",
            "| robot | tolerance | solver | success [%] | median [ms] | p95 [ms] | note |",
            "| --- | --- | --- | ---: | ---: | ---: | --- |",
        ]
        for robot, tol, label, rate, med, p95, note in parts["ik"]:
            if rate is None:
                out.append(f"| {robot} | {tol} | {label} | - | - | - | {note} |")
            else:
                out.append(
                    f"| {robot} | {tol} | {label} | {rate:.1f} | {med:.3f} | {p95:.3f} | {note} |"
                )
        out += [
            "",
            "TRAC-IK's published Panda figure: 99.7 % at 0.38 ms (its own C++ "
            "benchmark, 1e-5 tolerance).",
            "",
            f"Goals (issue 18), `{JUDGED}` (the point IK of `fp.PointIK` and `fpik solve` "
            "by default) at 1e-5 m / 1e-5 rad against TRAC-IK in the same run: success ≥ "
            "99.9 % within the limits, median ≤ 0.8x, p95 ≤ 1x.",
            "",
            "| robot | success [%] | median / TRAC-IK's | p95 / TRAC-IK's | goals met |",
            "| --- | ---: | ---: | ---: | --- |",
        ]
        for robot, rate, med, p95 in ik_goals(parts["ik"]):
            met = "yes" if rate >= 99.9 and med <= 0.8 and p95 <= 1.0 else "no"
            out.append(f"| {robot} | {rate:.1f} | {med:.2f} | {p95:.2f} | {met} |")
        out.append("")
    if "sweep" in parts:
        out += sweep.report(parts["sweep"])
    path.write_text("\n".join(out) + "\n", encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--skip-paper", action="store_true", help="do not time `fpik paper`")
    parser.add_argument(
        "--only", choices=["iter", "linalg", "many", "paper", "ik", "sweep"], action="append"
    )
    parser.add_argument("--out", type=Path, default=HERE / "RESULTS.md")
    parser.add_argument(
        "--ik-arms", nargs="+", choices=IK_ARMS, default=list(IK_ARMS), help="part 3's arms"
    )
    args = parser.parse_args(argv)
    command = "python benchmarks/run.py " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    warnings.simplefilter("ignore", AbstractRadiusWarning)
    wanted = set(args.only or ["iter", "linalg", "many", "paper", "ik", "sweep"])
    if args.skip_paper:
        wanted.discard("paper")
    parts: dict = {}
    if "iter" in wanted:
        parts["iter"] = per_iteration(args.quick, args.quiet)
    if "linalg" in wanted:
        parts["linalg"] = linalg.closed_forms()
    if "many" in wanted:
        parts["many"] = many_runs(args.quick, args.quiet)
    if "paper" in wanted:
        parts["paper"] = paper_wall_time(args.quick)
    if "ik" in wanted:
        parts["ik"] = point_ik(args.quick, args.quiet, tuple(args.ik_arms))
    if "sweep" in wanted:
        parts["sweep"] = sweep.sweep(args.quick)
    write(args.out, command.strip(), parts)
    if not args.quiet:
        print(args.out.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
