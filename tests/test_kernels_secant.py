"""The secant solver's compiled twin (kernels/secant.py) against its numpy reference.

Step by step: the reference drives a run (noise-free or noisy readings, dropped readings,
probes on or off, weights, limits, far starts, near-singular poses); at every iteration the twin
gets the same q, reading, target and commanded q (a probe's take-back needs the commanded q
bit for bit) and its proposal and diagnostics must match. Its state evolves on its own, so the
comparison covers the filters' whole history. Whole runs go through ``track`` in the compiled
lane against the generic lane (within the reference's own rounding sensitivity, as
tests/test_kernels_solvers.py asks of every twin; noisy runs too, in the compiled lane and
through ``CompiledSecantSolver`` in the generic one), and in lockstep groups against serial
runs.
"""

from __future__ import annotations

import copy
import re
from pathlib import Path

import numba
import numpy as np
import pytest

import fpik_pin as fp
from fpik_pin.batch import TrackTask, run_chunk
from fpik_pin.kernels import secant as ks
from fpik_pin.perturb import perturbed_twin
from fpik_pin.plant import with_noise
from fpik_pin.solvers.secant import CompiledSecantSolver
from fpik_pin.tracking import fast
from tests.helpers import NUDGE, Q0, NoisySensor, Sensor, rounding_sensitivity, scenario1_targets

#: A twin's proposal against the reference's [rad], relative to max(1, |Δq|), where the
#: reference is well conditioned: the two sum products in different orders.
REPLAY_TOL = 1e-10
#: Diagnostics relative to their size: a probe's amplitude and |G| read the filters' state, whose rounding
#: accumulates over a run (where it is learned from rounding-sized signals, noise-free).
DIAG_RTOL = {"probe": 1e-7, "filter_gain": 1e-9, "correction_norm": 1e-5}
#: How many times the reference's own sensitivity (q0 nudged) whole runs may differ by.
SENSITIVITY_FACTOR = 50.0
#: Nudged copies of the reference per iteration (the worst sets the tolerance).
NUDGES = 3
SCHEDULE = fp.Schedule(first=10, first_points=3, rest=4)
F = np.r_[np.full(9, 0.3), 1.0, 0.8, 1.0]
#: numba's LAPACK (and BLAS) wrappers: a compiled np.linalg or np.dot call links one of these.
LAPACK_SYMBOLS = re.compile(rb"numba_(?:x|ez_)\w+")


@pytest.fixture(scope="module")
def arms():
    panda = fp.Robot.from_example_robot_data("panda")
    ur5 = fp.Robot.from_example_robot_data("ur5")
    return {
        "paper": (fp.load_robot("paper:nominal"), fp.load_robot("paper:exact")),
        "panda": (panda, perturbed_twin(panda, np.random.default_rng(3))[0]),
        "ur5": (ur5, perturbed_twin(ur5, np.random.default_rng(4))[0]),
    }


def _path(nominal, q0, points, rate=1e-3):
    qs = np.tile(q0, (points, 1))
    qs[:, 0] += rate * np.arange(points)
    qs[:, 1] -= 0.5 * rate * np.arange(points)
    return np.array([nominal.pose12(q) for q in qs])


def _with_filters_of(solver, st):
    """A copy of the reference whose filters hold the twin's filter state (from ``st``)."""
    out = copy.deepcopy(solver)
    fields, m = ks.state_fields(solver.nq), solver.nq + 1
    for name, filt in zip(("lin", "ang"), out._filters, strict=True):
        o = fields[name]
        filt.started = bool(st[o] != 0.0)
        filt.theta = st[o + 1 : o + 1 + 3 * m].reshape(3, m).copy()
        filt.P = st[o + 1 + 3 * m : o + 1 + 3 * m + m * m].reshape(m, m).copy()
    return out


def _replay(nominal, exact, targets, q0, solver, *, per_point=4, noise=0.0, drop_every=0,
            limits=False):  # fmt: skip
    """The reference drives; the twin steps from the same inputs. Returns the probes made."""
    solver.reset(nominal, q0)
    compiled = solver.compiled_step()
    par, st = compiled.par.copy(), compiled.state.copy()
    ws = ks.workspace(nominal.nq, par.size, st.size)
    o_cm = ks.state_fields(nominal.nq)["commanded"]
    rng, sensitivity_rng, worst = np.random.default_rng(5), np.random.default_rng(0), 0.0

    def measure(q):
        return with_noise(exact.pose12(q), rng, noise, noise) if noise else exact.pose12(q)

    q, it, probes = q0.copy(), 0, 0
    reading = measure(q)
    qn, d = np.empty(nominal.nq), np.empty(len(ks.DIAG_KEYS))
    for target in targets:
        for _ in range(per_point):
            # The twin's filters evolve on their own (their rounding accumulates: compared
            # through the diagnostics); its step is held to the reference's from the same
            # filter state, and to that step's own rounding sensitivity.
            synced = _with_filters_of(solver, st)
            nudged = [copy.deepcopy(synced) for _ in range(NUDGES)]
            ref = solver.step(nominal, q, reading, target)
            same = synced.step(nominal, q, reading, target)
            J, Rj, pj, off = nominal.world_jacobians(q)
            ks.step(q, reading, target, J, Rj, pj, off, par, st, qn, d, ws)
            scale = max(1.0, float(np.abs(same.q - q).max()))
            # The reference's own rounding sensitivity, worst of NUDGES: its step from q, the
            # reading and its filters' state nudged by NUDGE (one nudge of q alone can miss it
            # where the model is ill-conditioned).
            sens, diag_sens = 0.0, dict.fromkeys(ks.DIAG_KEYS, 0.0)
            for other_solver in nudged:
                for filt in other_solver._filters:
                    E = sensitivity_rng.standard_normal(filt.P.shape)
                    filt.P = filt.P * (1.0 + 0.5 * NUDGE * (E + E.T))
                    filt.theta = filt.theta * (
                        1.0 + NUDGE * sensitivity_rng.standard_normal(filt.theta.shape)
                    )
                q_nudged = q + NUDGE * np.maximum(1.0, np.abs(q)) * sensitivity_rng.standard_normal(
                    q.size
                )
                reading_nudged = reading + NUDGE * np.maximum(
                    1.0, np.abs(reading)
                ) * sensitivity_rng.standard_normal(reading.size)
                other = other_solver.step(nominal, q_nudged, reading_nudged, target)
                sens = max(sens, float(np.abs(other.q - same.q).max()))
                for key in ks.DIAG_KEYS:
                    diag_sens[key] = max(diag_sens[key], abs(other.info[key] - same.info[key]))
            tol = max(REPLAY_TOL * scale, SENSITIVITY_FACTOR * sens)
            worst = max(worst, float(np.abs(qn - same.q).max()) / tol)
            np.testing.assert_allclose(qn, same.q, rtol=0, atol=tol, err_msg=f"iteration {it}")
            for key, value in zip(ks.DIAG_KEYS, d, strict=True):
                # The probe's amplitude from the same state; the filters' gain and |G| against
                # the reference's own history.
                want = (same if key == "probe" else ref).info[key]
                atol = SENSITIVITY_FACTOR * diag_sens[key]
                np.testing.assert_allclose(value, want, rtol=DIAG_RTOL[key], atol=atol,
                                           err_msg=f"{key} at iteration {it}")  # fmt: skip
            probes += ref.info["probe"] > 0
            st[o_cm : o_cm + nominal.nq] = ref.q  # "realized" is equality with the commanded q
            it += 1
            # A lost reading keeps the last accepted q and reading (as fp.Tracker does).
            if not (drop_every and it % drop_every == 0):
                q = np.clip(ref.q, nominal.lower, nominal.upper) if limits else ref.q.copy()
                reading = measure(q)
    print(f"worst difference / tolerance: {worst:.3g}")
    return probes


CASES = {
    # name: (arm, solver parameters, replay options)
    "noise-free": ("paper", {}, {}),
    "noise-free, no probes": ("paper", {"probe_need": 1e9}, {}),
    "noise 1e-6": ("paper", {"noise_std": 1e-6}, {"noise": 1e-6}),
    "noise 1e-4, raw reading": ("paper", {"noise_std": 1e-4, "raw_reading": True},
                                {"noise": 1e-4}),
    "noise 1e-5, dropped readings": ("paper", {"noise_std": 1e-5}, {"noise": 1e-5,
                                     "drop_every": 3}),
    # A small step_caution, so that the cautious shortening binds (at 1 it rarely does here).
    "cautious steps shortened": ("paper", {"noise_std": 1e-5, "step_caution": 0.05},
                                 {"noise": 1e-5}),
    "no uncertainty damping": ("paper", {"noise_std": 1e-5, "uncertainty_damping": 0.0},
                               {"noise": 1e-5}),
    "F and W weights": ("paper", {"F": F, "W": np.linspace(0.5, 1.0, 8)}, {}),
    "partial task (zero F)": ("paper", {"F": np.r_[np.zeros(9), 1.0, 1.0, 1.0]}, {}),
    "clamped": ("panda", {"noise_std": 1e-6}, {"noise": 1e-6, "limits": True}),
    "ur5, no null space": ("ur5", {"noise_std": 1e-5}, {"noise": 1e-5}),
}  # fmt: skip


@pytest.mark.parametrize("case", list(CASES))
def test_the_twin_matches_the_reference_step_by_step(arms, case):
    arm, params, options = CASES[case]
    nominal, exact = arms[arm]
    q0 = Q0 if arm == "paper" else nominal.middle_configuration()
    if options.get("limits"):  # start at a limit, so the clamp bites
        q0 = q0.copy()
        q0[3] = nominal.upper[3]
    targets = _path(exact, q0, 12)
    probes = _replay(nominal, exact, targets, q0, fp.SecantSolver(**params), **options)
    if "no probes" in case or arm == "ur5":
        assert probes == 0
    elif arm == "paper":
        assert probes > 0  # the probe path is exercised


def test_the_twin_matches_far_from_the_target_and_near_a_singularity(arms):
    nominal, exact = arms["paper"]
    far = _path(exact, Q0 + 1.2, 3)  # about a radian per joint away
    _replay(nominal, exact, far, Q0, fp.SecantSolver(), per_point=15)
    straight = np.zeros(nominal.nq)  # stretched out: a singular Jacobian
    _replay(nominal, exact, _path(exact, straight + 1e-4, 6), straight,
            fp.SecantSolver(noise_std=1e-6), noise=1e-6)  # fmt: skip


def test_probe_directions_come_from_the_seeded_block():
    nominal = fp.load_robot("paper:nominal")
    a, b = fp.SecantSolver(probe_seed=3), fp.SecantSolver(probe_seed=3)
    a.reset(nominal, Q0)
    b.reset(nominal, Q0)
    fields = ks.state_fields(nominal.nq)
    block = a.compiled_step().state[fields["dirs"] : fields["dirs"] + 128 * nominal.nq]
    expected = np.random.default_rng(3).normal(size=(128, nominal.nq))
    np.testing.assert_array_equal(block, expected.reshape(-1))
    np.testing.assert_array_equal(b.compiled_step().state, a.compiled_step().state)


@pytest.mark.parametrize("joint_limits", ["ignore", "clamp"])
@pytest.mark.parametrize("arm", ["paper", "ur5"])
def test_whole_runs_match_the_generic_lane(arms, arm, joint_limits):
    nominal, exact = arms[arm]
    q0 = Q0 if arm == "paper" else nominal.middle_configuration()
    targets = scenario1_targets(nominal, 30) if arm == "paper" else _path(exact, q0, 30)

    def run(plant, q_start):
        solver = fp.SecantSolver(F=F, W=np.linspace(0.5, 1.0, nominal.nq))
        return fp.track(nominal, plant, targets, q_start, solver, SCHEDULE,
                        joint_limits=joint_limits)  # fmt: skip

    twin, ref = run(fp.ModelPlant(exact), q0), run(Sensor(exact), q0)
    assert twin.status == ref.status == "ok"
    sensitivity = rounding_sensitivity(lambda q_: run(Sensor(exact), q_).q, ref.q, q0)
    tol = max(1e-12, SENSITIVITY_FACTOR * sensitivity)
    np.testing.assert_allclose(twin.q, ref.q, rtol=0, atol=tol)
    assert fp.metrics.summary(twin)["position_rms"] < 1e-6


def test_noisy_runs_of_the_twin_match_the_reference_in_either_lane(arms):
    """The twin on a noisy ModelPlant (the compiled lane) and through CompiledSecantSolver on a
    noisy sensor (the generic lane) against the reference on that sensor, the same noise."""
    nominal, exact = arms["paper"]
    targets = scenario1_targets(nominal, 20)

    def run(cls, q_start, plant=None):
        plant = plant or NoisySensor(exact, 1e-5, 1e-5, np.random.default_rng(2))
        return fp.track(nominal, plant, targets, q_start, cls.from_plant(plant), SCHEDULE)

    ref = run(fp.SecantSolver, Q0)
    compiled = run(fp.SecantSolver, Q0, fp.ModelPlant(exact, 1e-5, 1e-5, np.random.default_rng(2)))
    generic = run(CompiledSecantSolver, Q0)
    assert compiled.status == generic.status == ref.status == "ok"
    assert np.any(ref.diagnostics["probe"] > 0)
    nudged = []
    sensitivity = rounding_sensitivity(
        lambda q_: nudged.append(run(fp.SecantSolver, q_)) or nudged[-1].q, ref.q, Q0
    )
    tol = max(1e-12, SENSITIVITY_FACTOR * sensitivity)
    for twin in (compiled, generic):
        np.testing.assert_allclose(twin.q, ref.q, rtol=0, atol=tol)
        np.testing.assert_allclose(twin.measured, ref.measured, rtol=0, atol=tol)
        for key in ks.DIAG_KEYS:
            # A gain after a tiny step is as sensitive as that step: the reference's own spread.
            own = max(
                float(np.abs(r.diagnostics[key] - ref.diagnostics[key]).max()) for r in nudged
            )
            np.testing.assert_allclose(
                twin.diagnostics[key], ref.diagnostics[key], rtol=1e-5,
                atol=max(1e-9, SENSITIVITY_FACTOR * own),
            )  # fmt: skip


def test_the_secant_takes_the_compiled_lane_and_joins_lockstep_groups(arms):
    nominal, exact = arms["paper"]
    targets = scenario1_targets(nominal, 20)
    rng = np.random.default_rng(11)
    tasks = []
    for seed in range(3):
        q0 = Q0 + 0.05 * rng.standard_normal(nominal.nq)
        for solver in (fp.SecantSolver(probe_seed=seed), fp.PseudoinverseSolver()):
            tasks.append(TrackTask(nominal, fp.ModelPlant(exact), targets, q0, solver, SCHEDULE))
    assert fast.fusable(tasks[0].prepared())
    grouped = run_chunk(tasks)
    for task, result in zip(tasks, grouped, strict=True):
        serial = task.run()
        np.testing.assert_array_equal(result.q, serial.q)
        for key, value in serial.diagnostics.items():
            np.testing.assert_array_equal(result.diagnostics[key], value)
    solver = fp.SecantSolver()
    result = fp.track(nominal, fp.ModelPlant(exact), targets, Q0, solver, SCHEDULE)
    assert solver.probes == int(np.count_nonzero(result.diagnostics["probe"] > 0)) > 0


def _object_code(dispatcher) -> bytes:
    """The machine code numba made of ``dispatcher`` (compiled here or read from its cache)."""
    if not dispatcher.signatures:
        raise AssertionError(f"{dispatcher} was never compiled")
    library = dispatcher.overloads[dispatcher.signatures[0]].library
    try:
        return library.serialize_using_object_code()[2][0]
    except RuntimeError:  # loaded from numba's cache: the object code is in its files
        cache = Path(dispatcher._cache._cache_path)
        name = dispatcher.py_func.__qualname__
        files = sorted(cache.glob(f"{Path(dispatcher.py_func.__code__.co_filename).stem}"
                                  f".{name}-*.nbc"))  # fmt: skip
        assert files, f"no compiled code of {name} found in {cache}"
        return b"".join(f.read_bytes() for f in files)


def test_the_compiled_kernel_links_no_lapack(arms):
    nominal, _ = arms["paper"]
    solver = fp.SecantSolver()
    solver.reset(nominal, Q0)
    compiled = solver.compiled_step()
    w, t = ks.workspace(nominal.nq, compiled.par.size, compiled.state.size)
    J, Rj, pj, _ = nominal.world_jacobians(Q0)
    ks.core(w, 0, t, J, Rj, pj, 0, 0)
    assert not LAPACK_SYMBOLS.findall(_object_code(ks.core))

    # The check can fail: a compiled solve links numba's LAPACK wrapper.
    @numba.njit(cache=False)
    def inverting(a, b):
        return np.linalg.solve(a, b)

    inverting(np.eye(3), np.ones(3))
    assert LAPACK_SYMBOLS.findall(_object_code(inverting))
