"""Run a ride-comfort study from a scenario file:

    python harness/cosim.py                   # built-in default: ISO 5982 rigid-seat sweep
    python harness/cosim.py scenario.json

This first version drives the human_body FMU on its built-in ISO 5982 rigid-seat rig (the
foam seat and vehicle FMUs come with their issues): it builds the FMU (cached), runs it with
fmpy, and writes results/<name>/ with the time series, metrics, the apparent mass estimated
from the run (H1) against the peer model and the state space, and a short report.
Exit codes: 0 done, 2 invalid scenario (nothing written), 1 run failure (nothing written).
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SCHEMA_PATH = ROOT / "harness" / "scenario.schema.json"
DEFAULT_SCENARIO = {
    "name": "iso5982_rigid_seat_sweep",
    "description": "M50 occupant on a rigid seat (ISO 5982 condition), vertical log sweep "
                   "0.5-20 Hz at 1 m/s2",
    "occupant": "M50",
    "material": "calibrated",
    "condition": "iso5982_rigid_seat",
    "excitation": {"type": "sweep", "amplitude_m_s2": 1.0, "f_start_hz": 0.5, "f_end_hz": 20.0},
    "duration_s": 20.0,
    "step_s": 0.001,
}
SENSORS = ("head", "chest", "waist", "upper_arm", "lower_arm", "thigh", "leg")


class ScenarioError(ValueError):
    pass


def validate_scenario(data: dict) -> dict:
    """JSON-Schema validation with messages that name the field (and the nearest valid key)."""
    import difflib

    import jsonschema

    schema = json.loads(SCHEMA_PATH.read_text())
    errors = sorted(jsonschema.Draft202012Validator(schema).iter_errors(data), key=lambda e: e.path)
    if errors:
        msgs = []
        for e in errors:
            where = ".".join(str(p) for p in e.absolute_path) or "(top level)"
            msg = f"{where}: {e.message}"
            if e.validator == "additionalProperties":
                sub = schema
                for p in e.absolute_path:
                    sub = sub.get("properties", {}).get(p, sub)
                allowed = list(sub.get("properties", {}))
                for key in e.instance:
                    if key not in allowed:
                        near = difflib.get_close_matches(key, allowed, n=3)
                        msg = (f"{where}: unknown key '{key}'" +
                               (f" (did you mean {', '.join(near)}?)" if near else "") +
                               f"; valid keys: {', '.join(allowed)}")
            msgs.append(msg)
        raise ScenarioError("; ".join(msgs))
    exc = data["excitation"]
    if exc["type"] == "sweep" and exc["f_end_hz"] <= exc["f_start_hz"]:
        raise ScenarioError("excitation.f_end_hz: must be above excitation.f_start_hz")
    if data["step_s"] > data["duration_s"]:
        raise ScenarioError("step_s: longer than duration_s")
    return data


def floor_acceleration(exc: dict, t: np.ndarray) -> np.ndarray:
    """Vertical floor acceleration of the excitation (m/s^2)."""
    kind = exc["type"]
    if kind == "sine":
        return exc["amplitude_m_s2"] * np.sin(2 * np.pi * exc["frequency_hz"] * t)
    if kind == "sweep":
        f1, f2, T = exc["f_start_hz"], exc["f_end_hz"], t[-1]
        k = np.log(f2 / f1) / T
        phase = 2 * np.pi * f1 * (np.exp(k * t) - 1) / k
        return exc["amplitude_m_s2"] * np.sin(phase)
    # band-limited random (flat acceleration PSD over the band), reproducible from the seed
    rng = np.random.default_rng(exc.get("seed", 0))
    n = len(t)
    spec = rng.standard_normal(n // 2 + 1) + 1j * rng.standard_normal(n // 2 + 1)
    f = np.fft.rfftfreq(n, t[1] - t[0])
    spec[(f < exc.get("f_start_hz", 0.5)) | (f > exc.get("f_end_hz", 20.0))] = 0.0
    a = np.fft.irfft(spec, n)
    return exc["amplitude_m_s2"] * a / np.sqrt(np.mean(a**2))


def run(scenario: dict, results_root: Path, progress: bool = True) -> Path:
    from tqdm import tqdm

    from build.pipeline import build_human_body
    from harness.fmu_io import Fmu
    from models.human_model import iso5982_rig

    build = build_human_body(scenario["occupant"], scenario["material"])
    model = build.load_model()
    meta = model.meta
    params = iso5982_rig(meta["damping_ratio"], meta["stiffness_damping"]).as_dict()
    h, T = scenario["step_s"], scenario["duration_s"]
    n = int(round(T / h))
    t = np.arange(n + 1) * h
    a = floor_acceleration(scenario["excitation"], t)
    v = np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * h)])
    z = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * h)])
    outputs = [f"{s}_az" for s in SENSORS] + ["rig_Fz", "cushion_z"]
    rec = np.zeros((n + 1, len(outputs)))
    t0 = time.perf_counter()
    with Fmu(build.fmu[2], start_values=params) as fmu:
        rec[0] = fmu.get(outputs)
        bar = tqdm(total=n, desc=scenario["name"], unit="step", disable=not progress or n < 5000,
                   mininterval=0.5)
        for k in range(n):
            fmu.set({"floor_az": a[k], "floor_vz": v[k], "floor_z": z[k]})
            fmu.step(h)
            rec[k + 1] = fmu.get(outputs)
            bar.update()
        bar.close()
    wall = time.perf_counter() - t0

    tmp = Path(tempfile.mkdtemp(prefix=".tmp_", dir=results_root))
    try:
        _write_results(tmp, scenario, model, t, a, outputs, rec, wall, build)
        final = results_root / scenario["name"]
        if final.exists():
            shutil.rmtree(final)
        tmp.rename(final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final


def _write_results(out: Path, scenario, model, t, a, outputs, rec, wall, build):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy import signal

    from models.peer_model import normalised_apparent_mass

    header = "time_s,floor_az_m_s2," + ",".join(outputs)
    np.savetxt(out / "timeseries.csv", np.column_stack([t, a, rec]), delimiter=",",
               header=header, comments="", fmt="%.9g")
    fs = 1.0 / (t[1] - t[0])
    metrics = {"scenario": scenario["name"], "wall_time_s": round(wall, 3),
               "real_time_factor": round(t[-1] / wall, 2), "points": {}}
    for j, name in enumerate(outputs[:len(SENSORS)]):
        y = rec[:, j]
        f, p = signal.welch(y, fs, nperseg=min(len(y), 4096))
        metrics["points"][name.removesuffix("_az")] = {
            "peak_m_s2": float(np.abs(y).max()), "mean_m_s2": float(y.mean()),
            "rms_m_s2": float(np.sqrt(np.mean(y**2))),
            "dominant_frequency_hz": float(f[1:][np.argmax(p[1:])])}
    # apparent mass by the H1 estimator: rig force against floor acceleration
    nper = min(len(t), int(8 * fs))
    f, pxy = signal.csd(a, rec[:, outputs.index("rig_Fz")], fs, nperseg=nper)
    _, pxx = signal.welch(a, fs, nperseg=nper)
    band = (f >= 0.5) & (f <= 20.0)
    f_band, h1 = f[band], np.abs(pxy[band] / pxx[band])
    ss = np.abs(model.apparent_mass(f_band))
    metrics["apparent_mass"] = {
        "m_0p5_hz_kg": float(np.interp(0.5, f_band, h1)),
        "peak_frequency_hz": float(f_band[np.argmax(h1)]),
        "peak_normalised": float(h1.max() / np.interp(0.5, f_band, h1)),
        "max_deviation_from_state_space": float(np.max(np.abs(h1 / ss - 1.0)))}
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))

    fig, ax = plt.subplots(figsize=(7, 4.2))
    # both normalised at 0.5 Hz, the reference point of the peer curve
    ax.plot(f_band, h1 / np.interp(0.5, f_band, h1), label="co-simulation (H1 estimate)")
    ax.plot(f_band, ss / np.interp(0.5, f_band, ss), "--", label="state space (python-control)")
    ax.plot(f_band, normalised_apparent_mass(f_band), ":", label="Boileau & Rakheja 1998 (peer)")
    ax.set(xscale="log", xlabel="frequency (Hz)", ylabel="|M(f)| / |M(0.5 Hz)|",
           title=f"Apparent mass, {model.meta['occupant']} {model.meta['material']}, rigid seat")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "apparent_mass.png", dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(len(SENSORS), 1, figsize=(8, 10), sharex=True)
    for j, s in enumerate(SENSORS):
        ax[j].plot(t, rec[:, j], lw=0.6)
        ax[j].set_ylabel(f"{s}\n(m/s²)", fontsize=8)
    ax[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(out / "time_histories.png", dpi=110)
    plt.close(fig)

    lines = [f"# {scenario['name']}", "", scenario.get("description", ""), "",
             f"FMU: `{build.fmu[2]}` ({build.info['n_states']} states), "
             f"{t[-1]:.1f} s simulated in {wall:.2f} s ({t[-1] / wall:.1f}x real time).", "",
             "| point | peak (m/s²) | mean (m/s²) | r.m.s. (m/s²) | dominant f (Hz) |",
             "|---|---|---|---|---|"]
    for name, m in metrics["points"].items():
        lines.append(f"| {name} | {m['peak_m_s2']:.3f} | {m['mean_m_s2']:.4f} | "
                     f"{m['rms_m_s2']:.3f} | {m['dominant_frequency_hz']:.2f} |")
    am = metrics["apparent_mass"]
    lines += ["", f"Apparent mass: {am['m_0p5_hz_kg']:.1f} kg at 0.5 Hz, peak "
                  f"{am['peak_normalised']:.2f}x at {am['peak_frequency_hz']:.2f} Hz "
                  f"(largest deviation of the H1 estimate from the state space: "
                  f"{100 * am['max_deviation_from_state_space']:.1f} %).", "",
              "![apparent mass](apparent_mass.png)", "", "![time histories](time_histories.png)"]
    (out / "report.md").write_text("\n".join(lines) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenario", nargs="?", help="scenario JSON file (default: built-in)")
    ap.add_argument("--results", default=str(ROOT / "results"), help="results folder")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    try:
        if args.scenario:
            try:
                data = json.loads(Path(args.scenario).read_text())
            except FileNotFoundError:
                raise ScenarioError(f"scenario file not found: {args.scenario}") from None
            except json.JSONDecodeError as e:
                raise ScenarioError(f"{args.scenario}: not valid JSON (line {e.lineno}, "
                                    f"column {e.colno}: {e.msg})") from None
        else:
            data = dict(DEFAULT_SCENARIO)
        scenario = validate_scenario(data)
    except ScenarioError as e:
        print(f"error: invalid scenario: {e}", file=sys.stderr)
        return 2
    root = Path(args.results)
    root.mkdir(parents=True, exist_ok=True)
    try:
        out = run(scenario, root, progress=not args.no_progress)
    except Exception as e:   # a failed run says why and leaves nothing behind
        print(f"error: run failed: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    print(f"results written to {out}")
    print((out / "report.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
