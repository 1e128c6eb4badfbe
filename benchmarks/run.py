"""twipkit speed and scale benchmarks (issue 6): one command, one table, one JSON file.

    python benchmarks/run.py            # about 3-5 minutes on 2 cores
    python benchmarks/run.py --quick    # fewer repeats, smaller batches (a smoke run)

Writes ``benchmarks/results.json`` and prints the table. Sections:

(a) scenario S -- Muhammad et al. (2013)'s tracking run (20 s, 1 kHz, nonlinear muhammad2013 plant,
the
    conventional pole-placement gains K_1/N_1, reference x = 5 t, v = 5, psi = pi/18, x0 phi =
    pi/6): twipkit compiled (a RampReference and the study's Python callable), the engine's
    laws under SciPy's DOP853 (``simulate_reference``), python-control ``interconnect`` +
    ``input_output_response``, SciPy ``solve_ivp`` RK45; best-of wall and CPU time and the error
    against a tight reference *of the loop each simulates*: twipkit's sampled (ZOH) loop
    against ``simulate_reference`` (DOP853, rtol 1e-10); python-control and SciPy simulate
    the continuous static-feedback loop (python-control cannot mix a discrete controller
    with a continuous plant), checked against solve_ivp DOP853 rtol 1e-12.
(b) batch throughput, robot-steps/s (one robot-step = one 1 ms control step).
(c) model load, ``import twipkit``, JIT warm-up (empty cache vs cached).
(d) peak memory per robot (tracemalloc) for growing N.

Ratios, never assertions: targets are reported with their verdict. How the ratios are
measured (interleaved rounds, best-of, CPU or wall time): :data:`METHOD`, benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))

import model_load  # noqa: E402  (benchmarks/model_load.py)

TRACK_START = np.array([0.0, 5.0, math.pi / 18, 0.0, 0.0, 0.0])
TRACK_RATE = np.array([5.0, 0.0, 0.0, 0.0, 0.0, 0.0])
X0 = np.array([0.0, 0.0, 0.0, 0.0, math.pi / 6, 0.0])
DURATION = 20.0
DT = 1e-3


def _median_time(fn: Any, repeats: int) -> tuple[float, Any]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


# --------------------------------------------------------------------------- the method
# How the ratios the targets are judged on are measured (benchmarks/README.md, "How the
# ratios are measured"): the things compared run side by side in one process, in
# interleaved rounds (round r runs each once, in turn, the order reversed every other
# round: A B, B A, A B, ...), so that a change of the machine's load during the
# measurement falls on every side alike; each call's wall time (perf_counter) and CPU
# time (process_time: every thread of the process) are kept. The ratio a verdict uses is
# that of the sides' best-of (their fastest call): on a shared machine the noise is one
# sided (other jobs, interrupts, a core handed to someone else only ever slow a call
# down), so the fastest call is the estimate of a side's undisturbed cost (the rationale
# of Python's timeit: "the lowest value gives a lower bound for how fast your machine can
# run the given code snippet"). Where both sides run on one thread (one robot, scenario
# S, python-control) the verdict takes CPU time, which a loaded machine inflates far less
# than wall time (a call of milliseconds waits for a core as long as it runs); where they
# run on both cores (the batches) wall time, which is what a user waits for (their CPU
# time adds both threads' work). Beside it: the other time's ratio, the ratio of the
# medians, and the spread of the rounds' ratios (each round's pair run seconds apart).


METHOD = ("ratios: side by side in one process, interleaved rounds (A B, B A, ...); each "
          "ratio that of the sides' best-of (fastest) calls, in CPU time where both sides "
          "run on one thread, in wall time where they run on both cores; [the ratio of the "
          "medians, the range of the rounds' ratios, the other time's best-of ratio] beside "
          "it; rounds and calls per side in results.json; benchmarks/README.md, 'How the "
          "ratios are measured'")


def _rounds(fns: dict[str, Any], repeats: int,
            inner: dict[str, int] | None = None) -> tuple[dict[str, dict[str, list[float]]],
                                                          dict[str, Any]]:
    """``repeats`` interleaved rounds of the calls ``fns`` (name -> a function of no
    arguments): each round calls each once in turn (``inner[name]`` times in a row for a
    call far shorter than the others), the order reversed every other round.

    Returns each name's samples ``{"wall": [...], "cpu": [...], "round": [...]}`` (s; the
    round each call ran in) and each function's last return value.
    """
    inner = inner or {}
    samples = {k: {"wall": [], "cpu": [], "round": []} for k in fns}
    last: dict[str, Any] = {}
    names = list(fns)
    for r in range(repeats):
        for k in (names if r % 2 == 0 else names[::-1]):
            for _ in range(inner.get(k, 1)):
                c0 = time.process_time()
                t0 = time.perf_counter()
                last[k] = fns[k]()
                t1 = time.perf_counter()
                c1 = time.process_time()
                samples[k]["wall"].append(t1 - t0)
                samples[k]["cpu"].append(c1 - c0)
                samples[k]["round"].append(r)
    return samples, last


def _stats(s: dict[str, list[float]]) -> dict[str, Any]:
    """A side's summary: calls, best-of (min), median and max of wall and CPU time (s)."""
    w, c = s["wall"], s["cpu"]
    return {"calls": len(w), "wall_min_s": min(w), "wall_median_s": statistics.median(w),
            "wall_max_s": max(w), "cpu_min_s": min(c), "cpu_median_s": statistics.median(c)}


def _ratio(samples: dict[str, dict[str, list[float]]], num: str, den: str,
           basis: str = "wall") -> dict[str, Any]:
    """``num``'s time over ``den``'s: the verdict's ratio, best-of over best-of of the
    ``basis`` time ("cpu" where both sides run on one thread, "wall" where they run on
    several), and beside it the same of the other time, the ratio of the medians, and the
    ratios of the rounds (each round's best of either side) as median and range."""
    a, b = samples[num], samples[den]

    def per_round(s: dict[str, list[float]]) -> dict[int, float]:
        out: dict[int, float] = {}
        for r, w in zip(s["round"], s[basis]):
            out[r] = min(w, out.get(r, math.inf))
        return out

    ra, rb = per_round(a), per_round(b)
    pairs = [ra[r] / rb[r] for r in sorted(ra) if r in rb]
    return {"ratio": min(a[basis]) / min(b[basis]), "basis": basis,
            "ratio_wall": min(a["wall"]) / min(b["wall"]),
            "ratio_cpu": min(a["cpu"]) / min(b["cpu"]),
            "ratio_median": statistics.median(a[basis]) / statistics.median(b[basis]),
            "ratio_rounds_median": statistics.median(pairs),
            "ratio_rounds_range": [min(pairs), max(pairs)], "rounds": len(pairs)}


def _spread(f: dict[str, Any], fmt: str = ".2f", unit: str = "") -> str:
    """The figures beside a verdict's best-of ratio (:func:`_ratio`): which time it used,
    then [the ratio of the medians, the range of the rounds' ratios, the other time's
    best-of ratio], each number formatted with ``fmt`` and followed by ``unit``."""
    def num(x: float) -> str:
        return f"{x:{fmt}}{unit}"

    lo, hi = f["ratio_rounds_range"]
    basis, other = ("CPU", "wall") if f["basis"] == "cpu" else ("wall", "CPU")
    return (f" ({basis} time) [median {num(f['ratio_median'])}, {f['rounds']} rounds "
            f"{num(lo)}-{num(hi)}, {other} {num(f['ratio_' + other.lower()])}]")


def _ratio_text(r: dict[str, Any]) -> str:
    """One line of a ratio's figures (:func:`_ratio`), for the progress output."""
    return f"{r['ratio']:.3g}x{_spread(r, '.3g')}"


def _load() -> list[float]:
    """The machine's load averages (1, 5, 15 min), as ``uptime`` gives them."""
    return [round(v, 2) for v in os.getloadavg()]


def _track(t: float) -> np.ndarray:
    # the study's reference (twipkit.studies.muhammad2013._tracking_reference): a Python callable
    return np.array([5.0 * t, 5.0, math.pi / 18, 0.0, 0.0, 0.0])


# --------------------------------------------------------------------------- (a) scenario S
def scenario_s(repeats: int) -> dict[str, Any]:
    import control
    from scipy.integrate import solve_ivp

    from twipkit.control.factory import build_controller
    from twipkit.model import load_model
    from twipkit.sim.engine import RampReference, simulate, simulate_reference

    model = load_model("muhammad2013")
    ctrl = build_controller(model, {"kind": "conventional"}, DT)
    K, N = ctrl.design.K, ctrl.design.N
    ramp = RampReference(TRACK_START, TRACK_RATE)
    tp = np.linspace(0.0, DURATION, round(DURATION / DT) + 1)

    def tw(reference: Any) -> Any:
        return simulate(model, ctrl, duration=DURATION, x0=X0, reference=reference)

    res = tw(ramp)   # JIT / cache load outside the timing (the runs are deterministic)
    res_call = tw(_track)
    t0 = time.perf_counter()
    ref_zoh = simulate_reference(model, ctrl, duration=DURATION, x0=X0, reference=_track,
                                 rtol=1e-10)
    t_ref_zoh = time.perf_counter() - t0
    err_tw = float(np.max(np.abs(res.states[0] - ref_zoh.states[0])))
    err_call = float(np.max(np.abs(res_call.states[0] - ref_zoh.states[0])))
    agree = float(np.max(np.abs(res.states[0] - res_call.states[0])))

    # the continuous static-feedback loop u = -K x + N r(t)
    def f_plant(t: float, x: np.ndarray, u: np.ndarray, params: Any) -> np.ndarray:
        return model.state_derivative(x, u)

    plant = control.nlsys(f_plant, None, inputs=["u_left", "u_right"],
                          states=[f"x{i}" for i in range(6)],
                          outputs=[f"x{i}" for i in range(6)], name="plant")
    ctrl_sys = control.nlsys(
        None, lambda t, x, u, params: -K @ u[:6] + N @ u[6:],
        inputs=[f"x{i}" for i in range(6)] + [f"r{i}" for i in range(6)],
        outputs=["u_left", "u_right"], name="ctrl")
    loop = control.interconnect([plant, ctrl_sys], inplist=[f"r{i}" for i in range(6)],
                                outlist=[f"x{i}" for i in range(6)])
    r_pts = np.array([_track(t) for t in tp]).T

    def pc() -> Any:
        return control.input_output_response(loop, tp, r_pts, X0)

    def closed(t: float, x: np.ndarray) -> np.ndarray:
        return model.state_derivative(x, -K @ x + N @ _track(t))

    def rk45() -> Any:
        return solve_ivp(closed, (0.0, DURATION), X0, method="RK45", t_eval=tp)

    # side by side, interleaved rounds (the method: _rounds); twipkit's runs are over 100x
    # shorter than python-control's, so each round runs them several times
    samples, last = _rounds({"ramp": lambda: tw(ramp), "callable": lambda: tw(_track),
                             "python_control": pc, "rk45": rk45}, repeats,
                            inner={"ramp": 5, "callable": 3})
    resp, sol = last["python_control"], last["rk45"]
    st = {k: _stats(v) for k, v in samples.items()}
    t_ramp, t_call, t_pc, t_rk45 = (st[k]["wall_min_s"] for k in ("ramp", "callable",
                                                                  "python_control", "rk45"))
    vs_pc = _ratio(samples, "python_control", "ramp", "cpu")    # (one thread each)
    print(f"  vs python-control (RampReference): {_ratio_text(vs_pc)}")
    t0 = time.perf_counter()
    tight = solve_ivp(closed, (0.0, DURATION), X0, method="DOP853", t_eval=tp, rtol=1e-12,
                      atol=1e-12)
    t_tight = time.perf_counter() - t0
    err_pc = float(np.max(np.abs(np.asarray(resp.states) - tight.y)))
    err_rk45 = float(np.max(np.abs(sol.y - tight.y)))
    return {
        "description": "Muhammad et al. 2013 tracking run, 20 s at 1 kHz, 20,001 points; error = "
                       "max |state - reference| over the six states (m, rad, ...) and all points",
        "twipkit_compiled_ramp_s": t_ramp,
        "twipkit_compiled_callable_s": t_call,
        "python_control_s": t_pc,
        "scipy_rk45_s": t_rk45,
        "twipkit_error": err_tw, "twipkit_callable_error": err_call,
        "ramp_vs_callable_max_diff": agree,
        "python_control_error": err_pc, "scipy_rk45_error": err_rk45,
        "reference_zoh_s": t_ref_zoh, "reference_continuous_s": t_tight,
        "speedup_vs_python_control": vs_pc["ratio"],    # (best-of CPU: the method)
        "speedup_vs_python_control_wall": t_pc / t_ramp,
        "speedup_vs_python_control_callable": t_pc / t_call,
        "speedup_vs_scipy_rk45": t_rk45 / t_ramp,
        "method": f"best-of wall time of {repeats} interleaved rounds (twipkit 5 and 3 runs "
                  "a round)",
        "timings": st, "speedup_vs_python_control_figures": vs_pc,
    }


# --------------------------------------------------------------------------- (b) throughput
def _configs() -> dict[str, Any]:
    from twipkit.control.factory import build_controller, build_estimator
    from twipkit.model import load_model
    from twipkit.sim.actuators import TorqueActuator
    from twipkit.sim.sensors import Accelerometer, Gyro, WheelEncoders

    model = load_model("muhammad2013")
    sf = build_controller(model, {"kind": "conventional"}, DT)
    pid_cfg = {"kind": "pid", "gains": {"kp": 100.0, "ki": 0.0, "kd": 10.0}, "units": "si",
               "derivative": "rate", "yaw_loop": {"kp": 2.0, "kd": 0.5},
               "speed_loop": {"kp": 0.1, "error_limit": 0.5, "tilt_limit": 0.2}}

    def sensors() -> list[Any]:
        return [Accelerometer(rate_hz=None, mount_height=0.1, noise_std=0.05, seed=1),
                Gyro(rate_hz=None, noise_std=0.002, bias_random_walk=1e-4, seed=2),
                WheelEncoders(rate_hz=None, counts_per_rev=1024)]

    keys = tuple(k for s in sensors() for k in s.keys)
    est_sf = None
    try:
        # a = 0.999: a 1 s time constant at 1 kHz. With 0.98 (49 ms) the filter follows the
        # accelerometer's tilt, which the robot's own acceleration corrupts (a / g): under
        # the conventional gains the tilt estimate lags the true tilt by a factor 3-4, the
        # loop oscillates and every robot falls within 5-12 s (ok = 0 on the 20 s rows,
        # even at a zero reference); at 0.999 all 100 robots of the N = 100 row balance
        # the 20 s at both 0.5 m/s and 0 (0.995: none, 0.998: 0 and 88 %)
        est_sf = build_estimator(model, {"kind": "complementary", "a": 0.999}, DT, keys)
    except Exception as exc:  # reported, not fatal
        print(f"  (complementary estimator unavailable: {exc})")
    return {
        "state_feedback": dict(model=model, controller=sf, kw={}, rate_guess=3e7),
        "pid_family": dict(model=model, controller=build_controller(model, pid_cfg, DT),
                           kw={"actuator": TorqueActuator(torque_limit=20.0)}),
        "state_feedback_sensors": dict(model=model, controller=sf, sensors=sensors,
                                       estimator=est_sf, kw={}),
    }


def throughput(sizes: list[int], repeats: int, budget: float) -> dict[str, Any]:
    from twipkit.sim.engine import simulate
    from twipkit.sim.engine.run import why_not as run_why_not

    out: dict[str, Any] = {}
    rng = np.random.default_rng(0)
    for name, cfg in _configs().items():
        rows = []
        for n in sizes:
            sens = cfg.get("sensors")
            kw = dict(cfg["kw"])
            if sens is not None:
                kw["sensors"] = sens()
                kw["estimator"] = cfg["estimator"]
            path = "compiled" if run_why_not(cfg["model"], cfg["controller"],
                                                  **{k: kw.get(k) for k in (
                                                      "actuator", "sensors", "estimator")}
                                                  ) is None else "python parts"
            # ticks sized for about `budget` seconds a run
            rate_guess = cfg.get("rate_guess", 5e6) if path == "compiled" else \
                min(2e6, 3e3 * n)
            ticks = int(min(20000, max(20, budget * rate_guess / n)))
            x0 = np.zeros((n, 6))
            x0[:, 4] = rng.uniform(-0.1, 0.1, n)
            x0[:, 5] = rng.uniform(-0.2, 0.2, n)

            def go(ticks: int = ticks, x0: np.ndarray = x0, kw: dict = kw,
                   cfg: dict = cfg) -> Any:
                return simulate(cfg["model"], cfg["controller"], duration=ticks * DT, x0=x0,
                                reference=[0.0, 0.5, 0.0, 0.0, 0.0, 0.0],
                                record_every=ticks, **kw)

            go(10)   # warm-up (JIT cache, imports)
            t, res = _median_time(go, repeats if path == "compiled" else 1)
            ok = float(np.mean(res.ok))
            rows.append({"N": n, "ticks": ticks, "path": path, "seconds": t,
                         "robot_steps_per_s": n * ticks / t, "fraction_ok": ok})
            print(f"  {name:24s} N={n:>7d} ticks={ticks:>6d} {path:8s} "
                  f"{n * ticks / t:10.3g} robot-steps/s  ok={ok:.2f}")
        out[name] = rows
    return out


def plant_profile() -> dict[str, Any]:
    """Where a compiled robot-step goes: the cost of one plant right-hand side (4 per RK4
    step) measured alone, against the whole step."""
    from numba import njit, prange

    from twipkit.model import load_model
    from twipkit.sim.engine import compiled

    model = load_model("muhammad2013")
    cc = compiled._plant_constants(model, model.param_vector()[None, :])

    @njit(parallel=True, fastmath=compiled._FASTMATH)
    def evals(y: np.ndarray, cc: np.ndarray, reps: int) -> float:
        acc = 0.0
        for i in prange(y.shape[0]):
            out = np.empty(8)
            yy = y[i].copy()
            for _ in range(reps):
                compiled._rhs(cc, 0, yy, 0.1, 0.1, 0.0, 0.0, 0.0, out)
                yy[4] += 1e-9 * out[5]
            acc += yy[4]
        return acc

    y = np.zeros((10000, 8))
    y[:, 4] = 0.05
    evals(y, cc, 2)
    reps = 200
    t, _ = _median_time(lambda: evals(y, cc, reps), 3)
    rate = y.shape[0] * reps / t

    # the tick loop's RK4 substep alone (SIMD over the lanes of a block), one core
    from twipkit.sim.engine import run as engine_run

    n_blocks, ticks = 64, 200
    S = engine_run._plant_block(cc, n_blocks * compiled._W)
    rows = S.reshape(n_blocks, compiled._N_ROWS, compiled._W)     # (a view)
    rows[:, 4, :] = 0.05                    # phi
    rows[:, compiled._RALIVE, :] = 1.0

    @njit(fastmath=compiled._FASTMATH)
    def block_steps(S: np.ndarray, ticks: int) -> None:
        for _ in range(ticks):
            for b in range(S.shape[0]):
                compiled._rk4_lanes(S, b, compiled._W, 1e-3, 1.4, 1.0)

    block_steps(S, 1)
    tb, _ = _median_time(lambda: block_steps(S, ticks), 3)
    return {"plant_rhs_evals_per_s": rate, "rk4_step_bound_robot_steps_per_s": rate / 4,
            "block_rk4_steps_per_s_one_core": n_blocks * compiled._W * ticks / tb}


# --------------------------------------------------------------------------- (c) start-up
JIT = r"""
import time, math
t0 = time.perf_counter()
from twipkit.model import load_model
from twipkit.control.factory import build_controller
from twipkit.sim.engine import simulate
m = load_model("muhammad2013")
c = build_controller(m, {"kind": "conventional"}, 1e-3)
t1 = time.perf_counter()
simulate(m, c, duration=0.01, x0=[0, 0, 0, 0, 0.1, 0])
print(time.perf_counter() - t1)
# vectorisation evidence (machine code exists only when compiled, not when loaded from cache;
# the laws have none of their own: the tick kernel's holds the RK4 over a block's lanes)
import re
from twipkit.sim.engine import kernel
for sig, fn in kernel.tick_range.overloads.items():
    asm = fn.library.get_asm_str()
    if asm:
        print("ASM", len(re.findall(r"v\w+pd\s+%[yz]mm", asm)),
              len(re.findall(r"v\w+sd\s+%xmm", asm)), "ymm" if "%ymm" in asm else "",
              "zmm" if "%zmm" in asm else "")
"""


_WAIT_BACKGROUND = """
try:
    from twipkit.sim.engine import warm
except ImportError:     # a tree without the background compile
    pass
else:
    warm.wait_background(900.0)
"""


def _wait_background(env: dict[str, str]) -> None:
    """Wait for the engine's background compile on ``env``'s numba cache (the first
    compile in a process starts one: twipkit.sim.engine.warm) before that cache is
    deleted, and before the next measurement shares the cores with it."""
    subprocess.run([sys.executable, "-c", _WAIT_BACKGROUND], env=env, check=False)


def startup(quick: bool) -> dict[str, Any]:
    out = {
        "warm_import_load_linearize_s": statistics.median(
            model_load._fresh(model_load.WARM, 3 if quick else 5)),
        "import_twipkit_s": statistics.median(model_load._fresh(model_load.IMPORT,
                                                                3 if quick else 5)),
    }
    if not quick:
        out["cold_derive_and_generate_s"] = statistics.median(
            model_load._fresh(model_load.COLD, 1))
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}   # an empty cache, then a full one
        runs, cpus = [], []
        for _ in range(2):
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            proc = subprocess.run([sys.executable, "-c", JIT], capture_output=True, text=True,
                                  check=True, env=env)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpus.append((after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime))
            lines = proc.stdout.strip().splitlines()
            runs.append(float(lines[0]))
            asm = [ln.split()[1:] for ln in lines if ln.startswith("ASM")]
            if asm:
                out_asm = {"packed_double_ops": int(asm[0][0]),
                           "scalar_double_ops": int(asm[0][1]),
                           "vector_registers": " ".join(asm[0][2:])}
        _wait_background(env)
    out["jit_first_call_empty_cache_s"] = runs[0]
    out["jit_first_call_cached_s"] = runs[1]
    # the whole process's CPU time (the compile is single-threaded; steadier under load)
    out["jit_empty_cache_process_cpu_s"] = cpus[0]
    out["jit_cached_process_cpu_s"] = cpus[1]
    if asm_found := locals().get("out_asm"):
        out["plant_lanes_asm"] = asm_found
    return out


# --------------------------------------------------------------------------- (d) memory
def memory(sizes: list[int]) -> dict[str, Any]:
    from twipkit.control.factory import build_controller
    from twipkit.model import load_model
    from twipkit.sim.engine import simulate

    model = load_model("muhammad2013")
    ctrl = build_controller(model, {"kind": "conventional"}, DT)
    rows = []
    for n in sizes:
        x0 = np.zeros((n, 6))
        x0[:, 4] = 0.05
        tracemalloc.start()
        simulate(model, ctrl, duration=0.1, x0=x0, record_every=100)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        rows.append({"N": n, "peak_bytes": peak, "bytes_per_robot": peak / n})
    return {"recorded_samples": 2, "rows": rows,
            "note": "recording adds N * T * 18 * 8 bytes for T recorded ticks"}


# --------------------------------------------------------------------------- (e) the engine
def _realistic_setup(n: int) -> dict[str, Any]:
    """Muhammad et al. (2013)'s robot under LQR at 1 kHz, a lagged torque limit and a push;
    realistic: an IMU (accelerometer + gyro with bias walk), 1024-count encoders and a
    complementary filter, one noise stream per robot."""
    from twipkit.control.factory import build_controller, build_estimator
    from twipkit.model import load_model
    from twipkit.sim.actuators import TorqueActuator
    from twipkit.sim.disturbances import force_pulse
    from twipkit.sim.sensors import Accelerometer, Gyro, WheelEncoders

    model = load_model("muhammad2013")
    ctrl = build_controller(model, {"kind": "lqr", "q": {"phi": 100.0, "x": 1.0,
                                                         "psi": 1.0}}, DT)

    def sensors() -> list[Any]:
        return [Accelerometer(rate_hz=None, mount_height=0.1, noise_std=0.05,
                              seed=list(range(n))),
                Gyro(rate_hz=None, noise_std=0.002, bias_random_walk=1e-4,
                     seed=list(range(10 ** 6, 10 ** 6 + n))),
                WheelEncoders(rate_hz=None, counts_per_rev=1024)]

    keys = tuple(k for s in sensors() for k in s.keys)
    est = build_estimator(model, {"kind": "complementary", "a": 0.98}, DT, keys)
    x0 = np.zeros((n, 6))
    x0[:, 4] = 0.1
    return dict(model=model, ctrl=ctrl, sensors=sensors, est=est, x0=x0,
                kw=lambda: dict(actuator=TorqueActuator(torque_limit=20.0, time_constant=0.01),
                                disturbances=[force_pulse(start=0.3, duration=0.1,
                                                          force=20.0)]))


def realistic_vs_ideal(repeats: int) -> dict[str, Any]:
    from twipkit.sim.engine import simulate

    out: dict[str, Any] = {}
    for n, duration in ((1, 10.0), (2000, 1.0)):
        cfg = _realistic_setup(n)
        row: dict[str, Any] = {"N": n, "duration_s": duration}
        fns = {}
        for kind in ("ideal", "realistic"):
            def go(kind: str = kind, cfg: dict = cfg, duration: float = duration) -> Any:
                extra = {} if kind == "ideal" else {"sensors": cfg["sensors"](),
                                                    "estimator": cfg["est"]}
                return simulate(cfg["model"], cfg["ctrl"], duration=duration, x0=cfg["x0"],
                                record_every=100, **cfg["kw"](), **extra)

            go()   # cache load
            fns[kind] = go
        # side by side, interleaved rounds (the method: _rounds); one robot's runs take
        # milliseconds: five of each a round
        samples, last = _rounds(fns, repeats, inner={k: 5 if n == 1 else 1 for k in fns})
        for kind in fns:
            row[f"{kind}_s"] = min(samples[kind]["wall"])
            row[f"{kind}_kernel"] = last[kind].kernel
            row[f"{kind}_timings"] = _stats(samples[kind])
        fig = _ratio(samples, "realistic", "ideal", "cpu" if n == 1 else "wall")
        row["ratio"] = fig["ratio"]
        row["ratio_figures"] = fig
        print(f"  N={n:>5d} {duration:g} s: ideal {row['ideal_s']:.4f} s "
              f"({row['ideal_kernel']}), realistic {row['realistic_s']:.4f} s "
              f"({row['realistic_kernel']}): {_ratio_text(fig)}")
        out[f"N{n}"] = row
    return out


def _hand_scalar_loop() -> Any:
    """A plain hand-written scalar numba RK4 loop of scenario S: the generated equations,
    the conventional gains in their deviation form, the ramp reference, one 1 ms step per
    tick. Written here only, as the yardstick the issue names."""
    from numba import njit

    from twipkit.model.generated import torque

    acc = njit(inline="always", fastmath=True)(torque.accelerations)

    @njit(fastmath=True)
    def loop(x0: np.ndarray, K: np.ndarray, N: np.ndarray, x_op: np.ndarray,
             u_op: np.ndarray, p: np.ndarray, r0: np.ndarray, rr: np.ndarray, n: int,
             h: float, out: np.ndarray) -> None:
        y = np.zeros(8)
        y[:6] = x0
        k = np.empty((4, 8))
        tmp = np.empty(8)
        for step in range(n + 1):
            t = step * h
            u0 = u_op[0]
            u1 = u_op[1]
            for j in range(6):
                r = r0[j] + rr[j] * t
                u0 += -K[0, j] * (y[j] - x_op[j]) + N[0, j] * (r - x_op[j])
                u1 += -K[1, j] * (y[j] - x_op[j]) + N[1, j] * (r - x_op[j])
            for j in range(6):
                out[step, j] = y[j]
            if step == n:
                break
            for s in range(4):
                if s == 0:
                    for j in range(8):
                        tmp[j] = y[j]
                else:
                    c = h if s == 3 else 0.5 * h
                    for j in range(8):
                        tmp[j] = y[j] + c * k[s - 1, j]
                a0, a1, a2 = acc(tmp[2], tmp[4], tmp[1], tmp[3], tmp[5], u0, u1, 0.0, 0.0,
                                 0.0, p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8],
                                 p[9], p[10], p[11], p[12], p[13], p[14], p[15], p[16],
                                 p[17], p[18])
                k[s, 0] = tmp[1]
                k[s, 1] = a0
                k[s, 2] = tmp[3]
                k[s, 3] = a1
                k[s, 4] = tmp[5]
                k[s, 5] = a2
                k[s, 6] = tmp[1] * math.cos(tmp[2])
                k[s, 7] = tmp[1] * math.sin(tmp[2])
            for j in range(8):
                y[j] += h / 6.0 * (k[0, j] + 2.0 * (k[1, j] + k[2, j]) + k[3, j])

    return loop


def scenario_s_vs_hand(repeats: int) -> dict[str, Any]:
    """Scenario S through a scenario file (the user's route) against the hand-written loop."""
    import dataclasses

    from twipkit.config.assembly import run_scenario
    from twipkit.control.factory import build_controller
    from twipkit.model import load_model
    from twipkit.sim import scenario as sc

    text = f"""
[scenario]
name = "scenario-s"
seed = 1
duration = {DURATION}
[robot]
preset = "muhammad2013"
[controller]
kind = "conventional"
rate_hz = 1000.0
[initial]
phi = {math.pi / 6}
[reference]
v = 5.0
psi = {math.pi / 18}
x_rate = 5.0
"""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.toml"
        path.write_text(text)
        try:
            scen = sc.load_scenario(path)
        except Exception as exc:   # the scenario schema moved under us: say so
            return {"error": f"scenario file not accepted: {exc}"}
    scen = dataclasses.replace(scen)
    run_scenario(scen)
    # the split: the compiled kernel's own calls against everything else of the run
    # (Python: assembly, set-up, the result)
    from twipkit.sim.engine import kernel as tick

    kernel_times: list[float] = []

    def timed(fn: Any) -> Any:
        def call(*a: Any, **k: Any) -> Any:
            t0 = time.perf_counter()
            out = fn(*a, **k)
            kernel_times[-1] += time.perf_counter() - t0
            return out
        return call

    def file_run() -> Any:
        kernel_times.append(0.0)
        return run_scenario(scen)

    model = load_model("muhammad2013")
    ctrl = build_controller(model, {"kind": "conventional"}, DT)
    loop = _hand_scalar_loop()
    n = round(DURATION / DT)
    out = np.empty((n + 1, 6))
    args = (X0.copy(), np.ascontiguousarray(ctrl.design.K), np.ascontiguousarray(ctrl.design.N),
            np.asarray(ctrl._x_op, dtype=float), np.asarray(ctrl._u_op, dtype=float),
            model.param_vector(), TRACK_START, TRACK_RATE, n, DT, out)
    loop(*args)
    # the two side by side, interleaved rounds (the method: _rounds)
    saved = tick.tick_kernel
    tick.tick_kernel = timed(saved)
    try:
        # (runs of milliseconds: three of each a round)
        samples, last = _rounds({"file": file_run, "hand": lambda: loop(*args)}, repeats,
                                inner={"file": 3, "hand": 3})
    finally:
        tick.tick_kernel = saved
    res = last["file"]
    fig = _ratio(samples, "file", "hand", "cpu")    # (one thread each)
    t_file = min(samples["file"]["wall"])
    # the kernel's share of the fastest file run
    t_kernel = kernel_times[samples["file"]["wall"].index(t_file)]
    t_hand = min(samples["hand"]["wall"])
    diff = float(np.max(np.abs(out - res.states[0])))
    print(f"  scenario file {t_file * 1e3:.2f} ms ({res.kernel}: kernel {t_kernel * 1e3:.2f} ms, "
          f"the rest {(t_file - t_kernel) * 1e3:.2f} ms), hand-written scalar "
          f"{t_hand * 1e3:.2f} ms: {_ratio_text(fig)}; max |diff| {diff:.2g}")
    return {"scenario_file_s": t_file, "kernel": res.kernel, "kernel_call_s": t_kernel,
            "outside_kernel_s": t_file - t_kernel, "hand_scalar_s": t_hand,
            "ratio": fig["ratio"], "ratio_pairs": fig["ratio_rounds_median"],
            "ratio_figures": fig, "file_timings": _stats(samples["file"]),
            "hand_timings": _stats(samples["hand"]), "max_abs_diff": diff}


def _hand_batch_kernel() -> Any:
    """A hand-written SIMD-friendly numba batch kernel of the same model: structure of
    arrays, robots in the inner loop, state feedback and RK4 per tick (yardstick only)."""
    from numba import njit, prange

    from twipkit.model.generated import torque

    acc0 = njit(inline="always", fastmath=True)(torque.accelerations)

    @njit(inline="always", fastmath=True)
    def acc(psi, phi, v, w, pd, ul, ur, fb, fl, fr, p):
        return acc0(psi, phi, v, w, pd, ul, ur, fb, fl, fr, p[0], p[1], p[2], p[3], p[4],
                    p[5], p[6], p[7], p[8], p[9], p[10], p[11], p[12], p[13], p[14], p[15],
                    p[16], p[17], p[18])

    @njit(fastmath=True, parallel=True)
    def batch(Y: np.ndarray, K: np.ndarray, p: np.ndarray, ticks: int, h: float) -> None:
        n = Y.shape[1]
        chunk = 256
        for c in prange((n + chunk - 1) // chunk):
            lo = c * chunk
            hi = min(n, lo + chunk)
            for _ in range(ticks):
                for i in range(lo, hi):
                    x = (Y[0, i], Y[1, i], Y[2, i], Y[3, i], Y[4, i], Y[5, i])
                    u0 = 0.0
                    u1 = 0.0
                    for j in range(6):
                        u0 -= K[0, j] * x[j]
                        u1 -= K[1, j] * x[j]
                    v, psi, w, phi, pd = x[1], x[2], x[3], x[4], x[5]
                    a1, b1, c1 = acc(psi, phi, v, w, pd, u0, u1, 0.0, 0.0, 0.0, p)
                    v2, w2, p2 = v + 0.5 * h * a1, w + 0.5 * h * b1, pd + 0.5 * h * c1
                    a2, b2, c2 = acc(psi + 0.5 * h * w, phi + 0.5 * h * pd, v2, w2, p2, u0,
                                     u1, 0.0, 0.0, 0.0, p)
                    v3, w3, p3 = v + 0.5 * h * a2, w + 0.5 * h * b2, pd + 0.5 * h * c2
                    a3, b3, c3 = acc(psi + 0.5 * h * w2, phi + 0.5 * h * p2, v3, w3, p3, u0,
                                     u1, 0.0, 0.0, 0.0, p)
                    v4, w4, p4 = v + h * a3, w + h * b3, pd + h * c3
                    a4, b4, c4 = acc(psi + h * w3, phi + h * p3, v4, w4, p4, u0, u1, 0.0,
                                     0.0, 0.0, p)
                    h6 = h / 6.0
                    Y[0, i] = x[0] + h6 * (v + 2.0 * (v2 + v3) + v4)
                    Y[1, i] = v + h6 * (a1 + 2.0 * (a2 + a3) + a4)
                    Y[2, i] = psi + h6 * (w + 2.0 * (w2 + w3) + w4)
                    Y[3, i] = w + h6 * (b1 + 2.0 * (b2 + b3) + b4)
                    Y[4, i] = phi + h6 * (pd + 2.0 * (p2 + p3) + p4)
                    Y[5, i] = pd + h6 * (c1 + 2.0 * (c2 + c3) + c4)

    return batch


def batch_vs_hand(n: int, ticks: int, repeats: int) -> dict[str, Any]:
    from twipkit.control.factory import build_controller
    from twipkit.model import load_model
    from twipkit.sim.engine import simulate

    model = load_model("muhammad2013")
    ctrl = build_controller(model, {"kind": "lqr", "q": {"phi": 100.0, "x": 1.0,
                                                         "psi": 1.0}}, DT)
    rng = np.random.default_rng(0)
    x0 = np.zeros((n, 6))
    x0[:, 4] = rng.uniform(-0.1, 0.1, n)

    def eng() -> Any:
        return simulate(model, ctrl, duration=ticks * DT, x0=x0, record_every=ticks)

    res = eng()
    batch = _hand_batch_kernel()
    p = model.param_vector()
    K = np.ascontiguousarray(ctrl.design.K)
    Y = np.ascontiguousarray(x0.T)
    batch(Y.copy(), K, p, 2, DT)
    # realistic sensors + estimator batch against the ideal one
    cfg = _realistic_setup(n)
    kw = dict(duration=ticks * DT, x0=cfg["x0"], record_every=ticks)

    def realistic() -> Any:
        return simulate(cfg["model"], cfg["ctrl"], sensors=cfg["sensors"](),
                        estimator=cfg["est"], **kw)

    realistic()
    # the three side by side, interleaved rounds (the method: _rounds); all three run on
    # every core (wall time is what counts; their CPU time is every thread's)
    samples, _ = _rounds({"engine": eng, "hand": lambda: batch(Y.copy(), K, p, ticks, DT),
                          "realistic": realistic}, repeats)
    t_eng, t_hand, t_real = (min(samples[k]["wall"]) for k in ("engine", "hand",
                                                               "realistic"))
    vs_hand = _ratio(samples, "hand", "engine")
    vs_ideal = _ratio(samples, "engine", "realistic")
    out = {"N": n, "ticks": ticks, "engine_s": t_eng, "engine_kernel": res.kernel,
           "engine_robot_steps_per_s": n * ticks / t_eng, "hand_s": t_hand,
           "hand_robot_steps_per_s": n * ticks / t_hand, "ratio": vs_hand["ratio"],
           "ratio_figures": vs_hand, "timings": {k: _stats(v) for k, v in samples.items()}}
    print(f"  N={n} {ticks} ticks: engine {out['engine_robot_steps_per_s']:.3g} "
          f"({res.kernel}), hand-written batch {out['hand_robot_steps_per_s']:.3g} "
          f"robot-steps/s: engine/hand {_ratio_text(vs_hand)}")
    out["realistic_robot_steps_per_s"] = n * ticks / t_real
    out["realistic_over_ideal"] = vs_ideal["ratio"]
    out["realistic_over_ideal_figures"] = vs_ideal
    print(f"  realistic sensors + estimator batch {out['realistic_robot_steps_per_s']:.3g} "
          f"robot-steps/s, of the ideal batch: {_ratio_text(vs_ideal)}")
    return out


ENGINE_START = r"""
import time
t0 = time.perf_counter()
from twipkit.model import load_model
from twipkit.control.factory import build_controller, build_estimator
from twipkit.sim.engine import simulate
from twipkit.sim.sensors import Gyro, Accelerometer, WheelEncoders, TiltSensor
m = load_model("muhammad2013")
kind = "{kind}"
c = build_controller(m, {{"kind": "lqr", "q": {{"phi": 100.0, "x": 1.0, "psi": 1.0}}}}
                     if kind == "a" else {{"kind": "pid", "gains": {{"kp": 60.0, "ki": 0.0,
                     "kd": 6.0}}, "units": "si"}}, 1e-3)
if kind == "a":
    s = [Gyro(rate_hz=None, noise_std=0.01, seed=1),
         Accelerometer(rate_hz=None, mount_height=0.1, noise_std=0.02, seed=2),
         WheelEncoders(rate_hz=None, counts_per_rev=1024)]
    e = build_estimator(m, {{"kind": "complementary", "a": 0.98}}, 1e-3,
                        ("gyro_pitch", "gyro_yaw", "accel_forward", "accel_up",
                         "wheel_left", "wheel_right"))
else:
    s = [Gyro(rate_hz=500.0, noise_std=0.01, seed=1), TiltSensor(rate_hz=None,
         resolution=1e-3, seed=3), WheelEncoders(rate_hz=None, counts_per_rev=2048)]
    e = build_estimator(m, {{"kind": "kalman", "tilt_source": "tilt", "gyro_variance": 1e-4,
                        "bias_walk": 1e-6, "angle_variance": 1e-6}}, 1e-3,
                        ("gyro_pitch", "gyro_yaw", "tilt", "wheel_left", "wheel_right"))
t1 = time.perf_counter()
r = simulate(m, c, duration=0.01, x0=[0, 0, 0, 0, 0.1, 0], sensors=s, estimator=e)
print(time.perf_counter() - t1, time.perf_counter() - t0, r.kernel)
"""


FILING_COMMIT = "06e1a50"
"""main when issue 9 was filed: its first compiled run (ideal state feedback, the only loop it
compiled; the rest ran in numpy) took 9.1 s on an empty cache then, on that day's machine
(its benchmarks/results.json): the "about 9 s" the first run must not exceed. It is run
again here, side by side, since machines differ."""


def _timed_child(script: str, env: dict[str, str]) -> tuple[list[str], float]:
    """A fresh Python process's printed words and its CPU seconds."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          check=True, env=env)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return proc.stdout.split(), (after.ru_utime + after.ru_stime) - (before.ru_utime +
                                                                     before.ru_stime)


def filing_first_run() -> dict[str, Any] | None:
    """The first compiled run of :data:`FILING_COMMIT` (its ``src`` and its own start
    script, from git) on an empty cache; None where git or the commit is not at hand."""
    import re

    with tempfile.TemporaryDirectory() as tree:
        try:
            archive = subprocess.run(["git", "-C", str(HERE.resolve().parent), "archive",
                                      FILING_COMMIT, "src", "benchmarks/run.py"],
                                     capture_output=True, check=True)
            subprocess.run(["tar", "-x", "-C", tree], input=archive.stdout, check=True)
        except (OSError, subprocess.CalledProcessError):
            print(f"  (no baseline: git archive {FILING_COMMIT} failed)")
            return None
        text = Path(tree, "benchmarks", "run.py").read_text()
        script = re.search(r'JIT = r"""(.*?)\n# vectorisation', text, re.S).group(1)
        with tempfile.TemporaryDirectory() as cache:
            env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": str(Path(tree, "src"))}
            words, cpu = _timed_child(script, env)
    print(f"  the first compiled run at {FILING_COMMIT} (issue 9 filed), the same machine: "
          f"{float(words[0]):.2f} s, {cpu:.2f} s of CPU")
    return {"commit": FILING_COMMIT, "first_run_s": float(words[0]), "process_cpu_s": cpu}


def _start_case(label: str, kind: str, cache: str) -> dict[str, float]:
    """One run of :data:`ENGINE_START` (scenario ``kind``) in a fresh process on the numba
    cache ``cache``: its first ``simulate``, the whole script and the process's CPU, printed
    under ``label``; then the background compile it started is waited for (it goes on
    after the run), as before any measurement."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache}
    (first, total, kernel), cpu = _timed_child(ENGINE_START.format(kind=kind), env)
    print(f"  {label}: first simulate {float(first):.2f} s ({kernel}), whole script "
          f"{float(total):.2f} s, {cpu:.2f} s of CPU")
    _wait_background(env)
    return {"first_run_s": float(first), "process_s": float(total), "process_cpu_s": cpu}


def engine_start(pairs: int = 3) -> dict[str, Any]:
    """The tick kernel's first run with an empty numba cache (its core build), each beside
    the first compiled run at the issue's filing (:func:`filing_first_run`), in ``pairs``
    pairs one after the other (a machine's speed drifts over minutes: only a pair is
    side by side; the verdict takes each side's best); then a cached run, a cached run of
    a new combination of laws (another controller, estimator and sensor set), and the
    complete build's first run on another empty cache (kernel.complete_build); with the
    process's CPU time, which a loaded machine inflates far less than wall time (the
    compile is single-threaded)."""
    out: dict[str, Any] = {}
    runs: list[dict[str, float]] = []
    filing: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as cache, \
            tempfile.TemporaryDirectory() as other:
        for pair in range(pairs):
            with (contextlib.nullcontext(cache) if pair == 0
                  else tempfile.TemporaryDirectory()) as empty:
                runs.append(_start_case(f"empty_cache, pair {pair + 1}", "a", empty))
            base = filing_first_run()       # right after it
            if base is not None:
                filing.append(base)
        best = min(runs, key=lambda r: r["first_run_s"])
        out.update({f"empty_cache_{k}": v for k, v in best.items()})
        out["empty_cache_pairs"] = runs
        if filing:
            out["filing"] = {"commit": FILING_COMMIT,
                             "first_run_s": min(f["first_run_s"] for f in filing),
                             "process_cpu_s": min(f["process_cpu_s"] for f in filing),
                             "pairs": filing}
        for name, kind in (("cached", "a"), ("cached_new_combo", "b"),
                           ("empty_cache_complete", "b")):
            row = _start_case(name, kind, other if name.endswith("complete") else cache)
            out.update({f"{name}_{k}": v for k, v in row.items()})
    return out


def reproduce_all() -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "twipkit.cli", "reproduce", "all",
                               "--out", tmp], capture_output=True, text=True)
        t = time.perf_counter() - t0
    print(f"  twip reproduce all: {t:.1f} s (exit {proc.returncode})")
    return {"seconds": t, "exit": proc.returncode}


def engine_section(quick: bool) -> dict[str, Any]:
    print("(e) the engine ...", flush=True)
    res: dict[str, Any] = {"realistic_vs_ideal": realistic_vs_ideal(9 if quick else 11),
                           "scenario_s_vs_hand": scenario_s_vs_hand(15 if quick else 31),
                           "batch_vs_hand": batch_vs_hand(10000, 200 if quick else 1000,
                                                          11 if quick else 9),
                           "start": engine_start(2 if quick else 3)}
    if not quick:
        res["reproduce_all"] = reproduce_all()
    return res


def engine_verdicts(e: dict[str, Any]) -> list[str]:
    def v(ok: bool) -> str:
        return "met" if ok else "MISSED"

    def fig(f: dict[str, Any] | None) -> str:
        # (a results.json of an earlier method has no figures)
        return _spread(f) if f else ""

    lines = []
    for key, row in e["realistic_vs_ideal"].items():
        lines.append(f"realistic vs ideal {key} ({row['duration_s']:g} s): "
                     f"{row['ratio']:.2f}x{fig(row.get('ratio_figures'))} (target <= 3x: "
                     f"{v(row['ratio'] <= 3)}; goal 1.5x: {v(row['ratio'] <= 1.5)})")
    s = e["scenario_s_vs_hand"]
    if "ratio" in s:
        lines.append(f"scenario S file vs hand-written scalar RK4: {s['ratio']:.2f}x"
                     f"{fig(s.get('ratio_figures'))} (target <= 2x: {v(s['ratio'] <= 2)}; "
                     f"goal 1.5x: {v(s['ratio'] <= 1.5)})")
    b = e["batch_vs_hand"]
    lines.append(f"batch state feedback N={b['N']}: engine/hand-written {b['ratio']:.2f}x"
                 f"{fig(b.get('ratio_figures'))} (target >= 1: {v(b['ratio'] >= 1)})")
    # (three digits: the target's 1/3 is 0.333)
    lines.append(f"realistic batch / ideal batch: {b['realistic_over_ideal']:.3f}"
                 f"{fig(b.get('realistic_over_ideal_figures'))} (target >= 1/3: "
                 f"{v(b['realistic_over_ideal'] >= 1 / 3)})")
    st = e["start"]
    base = st.get("filing")
    first = st["empty_cache_first_run_s"]
    if base:
        pairs = base.get("pairs")
        each = "" if not pairs else (
            f", best of {len(pairs)} pairs; the pairs "
            + ", ".join(f"{r['first_run_s']:.1f}/{f['first_run_s']:.1f} s"
                        for r, f in zip(st["empty_cache_pairs"], pairs)))
        against = (f"the first compiled run at the issue's filing ({base['commit']}), "
                   f"the same machine: {base['first_run_s']:.1f} s: "
                   f"{v(first <= base['first_run_s'])}{each}")
    else:
        against = f"about 9 s: {v(first <= 9)}"
    complete = st.get("empty_cache_complete_first_run_s")
    lines.append(f"empty-cache first run {first:.1f} s (core build), process CPU "
                 f"{st['empty_cache_process_cpu_s']:.1f} s (target: no slower than "
                 f"{against})"
                 + ("" if complete is None else
                    f"; complete build {complete:.1f} s") + "; cached "
                 f"{st['cached_first_run_s']:.2f} s, new combination cached "
                 f"{st['cached_new_combo_first_run_s']:.2f} s (target < 1 s: "
                 f"{v(max(st['cached_first_run_s'], st['cached_new_combo_first_run_s']) < 1)})")
    return lines


# --------------------------------------------------------------------------- report
def _verdicts(res: dict[str, Any]) -> list[str]:
    s = res["scenario_s"]
    fast = s["speedup_vs_python_control"]
    better = s["twipkit_error"] <= s["python_control_error"]
    f = s.get("speedup_vs_python_control_figures")
    spread = _spread(f, ".0f", "x") if f else ""
    lines = [f"scenario S vs python-control: {fast:.0f}x{spread} (target >= 100x; "
             f"{'met' if fast >= 100 else 'MISSED'}), error {s['twipkit_error']:.2g} vs "
             f"{s['python_control_error']:.2g} ({'equal or better' if better else 'WORSE'})"]
    for name, factor in (("state_feedback", 1.0), ("pid_family", 3.0),
                         ("state_feedback_sensors", 3.0)):
        rows = [r for r in res["throughput"][name] if r["N"] >= 10000]
        if not rows:
            continue
        best = max(r["robot_steps_per_s"] for r in rows)
        target = 1e7 / factor
        verdict = "met" if best >= target else f"MISSED by {target / best:.1f}x"
        lines.append(f"{name}: {best:.3g} robot-steps/s at N >= 10,000 (target >= "
                     f"{target:.3g}; {verdict}; path {rows[0]['path']})")
    st = res["startup"]
    t = st["warm_import_load_linearize_s"]
    lines.append(f"import + load + linearise warm: {t:.2f} s (target < 1 s; "
                 f"{'met' if t < 1 else 'MISSED'})")
    return lines


def table(res: dict[str, Any]) -> str:
    s = res["scenario_s"]
    out = ["(a) scenario S (20 s, 1 kHz, 20,001 points)",
           f"  {'simulator':42s} {'best s':>9s} {'vs python-control':>18s} {'max error':>10s}"]
    rows = [("twipkit compiled, RampReference", s["twipkit_compiled_ramp_s"], s["twipkit_error"]),
            ("twipkit compiled, Python callable ref.", s["twipkit_compiled_callable_s"],
             s["twipkit_callable_error"]),
            ("twipkit simulate_reference (DOP853)**", s["reference_zoh_s"], 0.0),
            ("python-control input_output_response*", s["python_control_s"],
             s["python_control_error"]),
            ("SciPy solve_ivp RK45*", s["scipy_rk45_s"], s["scipy_rk45_error"])]
    for name, t, e in rows:
        out.append(f"  {name:42s} {t:9.4f} {s['python_control_s'] / t:17.1f}x {e:10.2g}")
    out.append(f"  best s: the fastest of {s.get('method', 'the runs')}; the reference rows "
               "run once")
    out.append("  * continuous static-feedback loop (python-control cannot sample the "
               "controller); errors are against each loop's own tight reference")
    out.append("  ** the engine's laws with SciPy's DOP853 (rtol 1e-10) between ticks: the "
               "twipkit rows' error reference")
    out.append(f"  RampReference vs callable reference, max |diff| over the run: "
               f"{s['ramp_vs_callable_max_diff']:.2g}")
    out.append("(b) batch throughput, robot-steps/s (1 robot-step = one 1 ms control step)")
    for name, rows_b in res["throughput"].items():
        cells = "  ".join(f"N={r['N']}: {r['robot_steps_per_s']:.3g} ({r['path']}, "
                          f"{r['ticks']} ticks)" for r in rows_b)
        out.append(f"  {name}: {cells}")
    prof = res.get("profile")
    if prof:
        out.append(f"  profile: plant RHS alone {prof['plant_rhs_evals_per_s']:.3g} evals/s "
                   f"-> RK4 bound {prof['rk4_step_bound_robot_steps_per_s']:.3g} "
                   "robot-steps/s (4 RHS per step)")
        if "block_rk4_steps_per_s_one_core" in prof:
            out.append(f"  profile: the plant's RK4 substep alone (SIMD lanes), one core "
                       f"{prof['block_rk4_steps_per_s_one_core']:.3g} robot-steps/s")
    st = res["startup"]
    out.append("(c) start-up")
    for k, v in st.items():
        if isinstance(v, dict):
            out.append(f"  {k:40s} " + ", ".join(f"{a}={b}" for a, b in v.items()))
        else:
            out.append(f"  {k:40s} {v:8.3f} s")
    out.append("(d) peak memory per robot (tracemalloc, 2 recorded samples)")
    for r in res["memory"]["rows"]:
        out.append(f"  N={r['N']:>7d}: {r['peak_bytes'] / 2**20:8.2f} MiB, "
                   f"{r['bytes_per_robot']:7.0f} B/robot")
    out.append("targets")
    out.extend("  " + v for v in _verdicts(res))
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, smaller batches")
    ap.add_argument("--engine-only", action="store_true",
                    help="only section (e), merged into an existing results.json")
    args = ap.parse_args()
    q = args.quick
    load0 = _load()
    print(f"load average at the start {load0} (1, 5, 15 min)", flush=True)
    if args.engine_only:
        path = HERE / "results.json"
        res = json.loads(path.read_text()) if path.exists() else {}
        res["engine"] = engine_section(q)
        res["engine_verdicts"] = engine_verdicts(res["engine"])
        res["method"] = METHOD
        res.setdefault("machine", {})["load_engine_only"] = [load0, _load()]
        path.write_text(json.dumps(res, indent=2))
        print(METHOD)
        print("\n".join(res["engine_verdicts"]))
        print(f"load average at the start {load0}, at the end {_load()}")
        return
    res: dict[str, Any] = {"machine": {"python": platform.python_version(),
                                       "cpus": os.cpu_count(),
                                       "platform": platform.platform(),
                                       "load_start": load0}}
    print("(a) scenario S ...", flush=True)
    res["scenario_s"] = scenario_s(repeats=5 if q else 9)
    print("(b) throughput ...", flush=True)
    sizes = [1, 100, 10000] if q else [1, 100, 10000, 100000]
    res["throughput"] = throughput(sizes, repeats=1 if q else 3, budget=0.3 if q else 1.0)
    res["profile"] = plant_profile()
    print("(c) start-up ...", flush=True)
    res["startup"] = startup(q)
    print("(d) memory ...", flush=True)
    res["memory"] = memory([1000, 10000, 100000])
    res["engine"] = engine_section(q)
    res["verdicts"] = _verdicts(res)
    res["engine_verdicts"] = engine_verdicts(res["engine"])
    res["method"] = METHOD
    res["machine"]["load_end"] = _load()
    (HERE / "results.json").write_text(json.dumps(res, indent=2))
    print(table(res))
    print(METHOD)
    print("\n".join(res["engine_verdicts"]))
    print(f"load average at the start {load0}, at the end {res['machine']['load_end']}")


if __name__ == "__main__":
    main()
