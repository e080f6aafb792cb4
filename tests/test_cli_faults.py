"""Bad input and faults against the command line: one clear line, a non-zero exit, in
seconds, and nothing written or replaced.  Each row is what a user could type."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest

from mjgait.cli import main

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "falisse2019_subject1_gait_cycle.csv"
needs_data = pytest.mark.skipif(not DATA.is_file(), reason=f"shared gait data not found at {DATA}")


def _reference(tmp: Path, scale_angles: float = 1.0, nan_column: str | None = None, scale_grf: float = 1.0) -> Path:
    """The shared data with its angle (or GRF) columns scaled or one column blanked."""
    lines = DATA.read_text().splitlines()
    header = lines[0].split(",")
    rows = [ln.split(",") for ln in lines[1:]]
    for j, name in enumerate(header):
        for r in rows:
            if "_deg_" in name and (name.endswith("_mean") or scale_angles < 1):
                r[j] = repr(float(r[j]) * scale_angles)
            if "_pctbw_" in name:
                r[j] = repr(float(r[j]) * scale_grf)
            if name == nan_column:
                r[j] = "nan"
    path = tmp / f"ref_{scale_angles:g}_{nan_column}_{scale_grf:g}.csv"
    path.write_text("\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n")
    return path


@pytest.fixture
def files(tmp_path):
    f = {}
    f["binary"] = tmp_path / "binary.csv"
    f["binary"].write_bytes(np.random.default_rng(0).bytes(4000))
    def folder(name, npz=None, json_text=None, cut=False):
        path = tmp_path / name
        path.mkdir()
        if isinstance(npz, bytes):
            (path / "solution.npz").write_bytes(npz)
        else:
            np.savez(path / "solution.npz", **npz)
        if cut:
            data = (path / "solution.npz").read_bytes()
            (path / "solution.npz").write_bytes(data[: len(data) // 2])
        if json_text is not None:
            (path / "solution.json").write_text(json_text)
        f[name] = path

    folder("npz_without_json", {"X": np.zeros((3, 2))})
    folder("truncated_npz", {"X": np.zeros((50, 40)), "U": np.zeros((49, 20))}, "{}", cut=True)
    folder("random_npz", np.random.default_rng(1).bytes(3000), "{}")
    folder("corrupt_json", {"X": np.zeros((5, 4)), "U": np.zeros((4, 2)), "T": np.array(0.5)}, "{not json")
    f["a_file"] = tmp_path / "plain.txt"
    f["a_file"].write_text("x")
    result = tmp_path / "done"
    result.mkdir()
    (result / "summary.json").write_text(json.dumps({"success": True}))
    (result / "solution.npz").write_bytes(b"good result")
    f["result"] = result
    design = tmp_path / "prosthesis_design"
    (design / "start").mkdir(parents=True)
    (design / "design.json").write_text(json.dumps({"device": "prosthesis", "objective": "metabolic"}))
    f["design"] = design
    if DATA.is_file():
        f["deg57"] = _reference(tmp_path, scale_angles=57.3)
        f["nan_knee"] = _reference(tmp_path, nan_column="knee_angle_deg_mean")
        f["radians"] = _reference(tmp_path, scale_angles=math.pi / 180)
        f["grf_bw"] = _reference(tmp_path, scale_grf=0.01)
    return f


WALK = ["predict", "--out", "{out}", "--quiet"]
CASES = {
    # numbers
    "threads -1": (WALK + ["--threads=-1"], "--threads"),
    "threads 0": (WALK + ["--threads", "0"], "--threads"),
    "processes 0": (WALK + ["--processes", "0"], "--processes"),
    "intervals 100000": (WALK + ["--intervals", "100000"], "--intervals"),
    "intervals 2": (WALK + ["--intervals", "2"], "--intervals"),
    "speed nan": (WALK + ["--speed", "nan"], "--speed"),
    "speed inf": (WALK + ["--speed", "inf"], "--speed"),
    "speed 40": (WALK + ["--speed", "40"], "--speed"),
    "max-iter -1": (WALK + ["--max-iter=-1"], "--max-iter"),
    "substeps 0": (WALK + ["--substeps", "0"], "--substeps"),
    "print-every -5": (["predict", "--out", "{out}", "--print-every=-5"], "--print-every"),
    "unknown metabolic model": (["predict", "--out", "{out}", "--metabolics", "margaria"],
                                "known: umberger2003, umberger2010, uchida2016, bhargava2004"),
    "unknown cost": (WALK + ["--cost", "J99"], "J99"),
    "unknown variant": (WALK + ["--variant", "nope"], "known: compliant, rigid, table-s1, amputee"),
    "weights count": (WALK + ["--weights", "1,2"], "weight"),
    "weights nan": (WALK + ["--weights", "nan,1,1,1"], "finite"),
    "weights negative": (WALK + ["--weights=-1,1,1,1"], "weight"),
    # input files
    "guess missing": (WALK + ["--guess", "{tmp}/nowhere"], "--guess"),
    "guess npz without json": (WALK + ["--guess", "{npz_without_json}"], "--guess"),
    "guess truncated npz": (WALK + ["--guess", "{truncated_npz}"], "--guess"),
    "guess random npz": (WALK + ["--guess", "{random_npz}"], "--guess"),
    "guess corrupt json": (WALK + ["--guess", "{corrupt_json}"], "--guess"),
    "reference binary": (WALK + ["--reference", "{binary}"], "--reference"),
    "reference missing": (WALK + ["--reference", "{tmp}/none.csv"], "--reference"),
    "reference is a folder": (WALK + ["--reference", "{tmp}"], "--reference"),
    "track reference binary": (["track", "--out", "{out}", "--reference", "{binary}"], "--reference"),
    "track no reference": (["track", "--out", "{out}"], "--reference"),
    "track weight nan": (["track", "--out", "{out}", "--weight", "nan"], "--weight"),
    # output folders
    "out is a file": (["predict", "--out", "{a_file}"], "not a folder"),
    "out below a file": (["predict", "--out", "{a_file}/sub"], "{a_file}"),
    "out holds a result": (["predict", "--out", "{result}", "--quiet"], "--force"),
    # bilevel
    "true weights nan": (["bilevel", "synthetic", "--out", "{out}", "--true-weights", "nan,1,1,1"], "--true-weights"),
    "true weights count": (["bilevel", "synthetic", "--out", "{out}", "--true-weights", "1,1,1"], "--true-weights"),
    "lower above upper": (["bilevel", "synthetic", "--out", "{out}", "--lower", "10,1,1,1", "--upper", "1,2,2,2"],
                          "--lower"),
    "lower count": (["bilevel", "synthetic", "--out", "{out}", "--lower", "1,1,1"], "--lower"),
    "generations 0": (["bilevel", "synthetic", "--out", "{out}", "--generations", "0"], "--generations"),
    "popsize 1": (["bilevel", "synthetic", "--out", "{out}", "--popsize", "1"], "--popsize"),
    "scheduler not an address": (["bilevel", "synthetic", "--out", "{out}", "--scheduler", "localhost"], "--scheduler"),
    "resume and force": (["bilevel", "synthetic", "--out", "{out}", "--resume", "--force"], "--resume"),
    "resume nothing": (["bilevel", "synthetic", "--out", "{out}", "--resume"], "nothing to resume"),
    "unknown strategy": (["bilevel", "synthetic", "--out", "{out}", "--strategy", "newton"],
                         "known: cma, local, cma+local"),
    "render width 0": (["render", "{result}", "--out", "{tmp}/v.mp4", "--width", "0"], "--width"),
    "render height -5": (["render", "{result}", "--out", "{tmp}/v.mp4", "--height=-5"], "--height"),
    "experimental reference binary": (["bilevel", "experimental", "--out", "{out}", "--reference", "{binary}"],
                                      "--reference"),
    # amputee and device design
    "amputee half stride": (WALK + ["--variant", "amputee"], "--stride full"),
    "stride unknown": (WALK + ["--stride", "quarter"], "--stride"),
    "socket cost without socket": (WALK + ["--cost", "J_A5", "--intervals", "8", "--max-iter", "0"], "socket"),
    "design unknown objective": (["design", "prosthesis", "--out", "{out}", "--objective", "comfort"], "--objective"),
    "design exo socket": (["design", "exo", "--out", "{out}", "--objective", "socket"], "metabolic"),
    "design bounds inverted": (["design", "prosthesis", "--out", "{out}", "--lower", "800,100", "--upper",
                                "400,1500"], "lower < upper"),
    "design stiffness negative": (["design", "prosthesis", "--out", "{out}", "--lower=-5,100"], "--lower"),
    "design stiffness nan": (["design", "prosthesis", "--out", "{out}", "--upper", "nan,1500"], "--upper"),
    "design threads -1": (["design", "prosthesis", "--out", "{out}", "--threads=-1"], "--threads"),
    "design resume and force": (["design", "exo", "--out", "{out}", "--resume", "--force"], "--resume"),
    "design out is a file": (["design", "exo", "--out", "{a_file}"], "is a file"),
    "design out holds a walking result": (["design", "exo", "--out", "{result}", "--force"], "holds a walking result"),
    "design resume a walking result": (["design", "exo", "--out", "{result}", "--resume"], "holds a walking result"),
    "design resume nothing": (["design", "exo", "--out", "{out}", "--resume"], "nothing to resume"),
    "design resume another device": (["design", "exo", "--out", "{design}", "--resume"],
                                     "holds a prosthesis design (metabolic), not an exo design"),
    "design over another design": (["design", "exo", "--out", "{design}"], "--force to replace it"),
    "design popsize 100000": (["design", "exo", "--out", "{out}", "--popsize", "100000"], "--popsize"),
    "design scheduler unreachable": (["design", "exo", "--out", "{out}", "--scheduler", "tcp://127.0.0.1:1"],
                                     "no Dask scheduler answers"),
    "synthetic scheduler unreachable": (["bilevel", "synthetic", "--out", "{out}", "--scheduler",
                                         "tcp://127.0.0.1:1"], "no Dask scheduler answers"),
    "study elbow intervals 0": (["study", "elbow", "--out", "{out}", "--intervals", "0"], "--intervals"),
    "study docs missing": (["study", "elbow", "--out", "{out}", "--docs", "{tmp}/none.md"], "--docs"),
    "experimental cost without parameters": (["bilevel", "experimental", "--out", "{out}", "--reference", "{binary}",
                                              "--cost", "J2"], "no parameters"),
    "experimental start count for J4": (["bilevel", "experimental", "--out", "{out}", "--reference", "{binary}",
                                         "--cost", "J4", "--start-weights", "5,5"], "--start-weights"),
    "rerun viewer not listening": (WALK + ["--rerun", "127.0.0.1:1"], "no Rerun viewer answers at 127.0.0.1:1"),
    # others
    "info unknown model": (["info", "{tmp}/nomodel.xml"], "nomodel"),
    "view missing recording": (["view", "{tmp}/none.rrd"], "none.rrd"),
    "arm unknown device": (["arm", "--device", "jetpack", "--task", "tracking", "--out", "{out}"], "jetpack"),
    "arm intervals 0": (["arm", "--device", "na", "--task", "tracking", "--out", "{out}", "--intervals", "0"],
                        "--intervals"),
    "toy popsize 0": (["bilevel", "toy", "--out", "{out}", "--popsize", "0"], "--popsize"),
}
DATA_CASES = {
    "experimental tolx negative": (["bilevel", "experimental", "--out", "{out}", "--reference", str(DATA),
                                    "--tolx=-1"], "--tolx"),
    "reference angles x57": (WALK + ["--reference", "{deg57}"], "plausible"),
    "track reference angles x57": (["track", "--out", "{out}", "--reference", "{deg57}"], "plausible"),
    "reference NaN column": (WALK + ["--reference", "{nan_knee}"], "knee_angle"),
    "reference angles in radians": (WALK + ["--reference", "{radians}"], "are these radians"),
    "track reference angles in radians": (["track", "--out", "{out}", "--reference", "{radians}"], "radians"),
    "reference GRFs in BW": (WALK + ["--reference", "{grf_bw}"], "are these body weights"),
    "experimental GRFs in BW": (["bilevel", "experimental", "--out", "{out}", "--reference", "{grf_bw}"],
                                "body weights"),
    "experimental NaN column": (["bilevel", "experimental", "--out", "{out}", "--reference", "{nan_knee}"],
                                "knee_angle"),
    "study over a walking result": (["study", "survey", "--out", "{result}", "--reference", str(DATA)],
                                    "holds a walking result"),
    "survey case of the amputee": (["study", "survey", "--out", "{out}", "--reference", str(DATA), "--cases",
                                    "JT,J_A5"], "--cases: unknown J_A5 for the survey"),
    "survey unknown case": (["study", "survey", "--out", "{out}", "--reference", str(DATA), "--cases", "J99"],
                            "--cases: unknown J99"),
    "survey intervals 0": (["study", "survey", "--out", "{out}", "--reference", str(DATA), "--intervals", "0"],
                           "--intervals must be at least 4"),
    "survey docs binary": (["study", "survey", "--out", "{out}", "--reference", str(DATA), "--docs", "{binary}"],
                           "--docs"),
}


def _run(argv, files, tmp_path, capsys):
    subs = {k: str(v) for k, v in files.items()} | {"out": str(tmp_path / "out"), "tmp": str(tmp_path)}
    argv = [a.format(**subs) for a in argv]
    t0 = time.perf_counter()
    code = main(argv)
    return code, time.perf_counter() - t0, capsys.readouterr(), subs


@pytest.mark.parametrize("name", sorted(CASES) + [pytest.param(n, marks=needs_data) for n in sorted(DATA_CASES)])
def test_bad_input_is_one_line_in_seconds(name, files, tmp_path, capsys):
    argv, needle = {**CASES, **DATA_CASES}[name]
    code, seconds, cap, subs = _run(argv, files, tmp_path, capsys)
    lines = [ln for ln in cap.err.splitlines() if ln.strip()]
    assert code != 0, f"{name}: exit 0; stderr {cap.err!r}"
    assert len(lines) == 1 and lines[0].startswith("mjgait: "), f"{name}: {cap.err!r}"
    assert "Traceback" not in cap.err
    assert needle.format(**subs).lower() in lines[0].lower(), f"{name}: {lines[0]!r} does not name {needle!r}"
    assert seconds < 20, f"{name}: the error took {seconds:.1f} s"
    assert not (tmp_path / "out" / "summary.json").exists()


def test_a_result_is_not_replaced_without_force(files, tmp_path, capsys):
    before = {p.name: p.read_bytes() for p in files["result"].iterdir()}
    code, _, cap, _ = _run(["predict", "--out", "{result}", "--max-iter", "2", "--quiet"], files, tmp_path, capsys)
    assert code == 2
    assert {p.name: p.read_bytes() for p in files["result"].iterdir()} == before


def test_debug_shows_the_traceback(files, tmp_path):
    with pytest.raises(Exception, match="--threads"):
        main(["--debug", "predict", "--out", str(tmp_path / "o"), "--threads=-1"])


def test_ctrl_c_stops_a_solve_in_seconds_and_keeps_the_old_result(files, tmp_path):
    """SIGINT in the middle of IPOPT: exit 130 within seconds, the forced-over result intact."""
    import os
    import signal
    import subprocess
    import sys

    before = {p.name: p.read_bytes() for p in files["result"].iterdir()}
    cmd = [sys.executable, "-X", "faulthandler", "-c", "import sys; from mjgait.cli import main; sys.exit(main())",
           "predict", "--intervals", "6", "--out", str(files["result"]), "--force", "--print-every", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    lines = []
    deadline = time.monotonic() + 120
    for line in proc.stdout:  # wait until IPOPT iterates
        lines.append(line)
        if "iter    2" in line or time.monotonic() > deadline:
            break
    os.kill(proc.pid, signal.SIGINT)
    t0 = time.monotonic()
    _, err = proc.communicate(timeout=60)
    assert time.monotonic() - t0 < 10
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1].startswith("mjgait: interrupted")
    assert "Traceback" not in err
    assert {p.name: p.read_bytes() for p in files["result"].iterdir()} == before
    assert not any(p.name.startswith(".done.new-") for p in files["result"].parent.iterdir())


def test_a_mujoco_gl_that_mujoco_refuses_breaks_no_command_but_render(files, tmp_path):
    """MUJOCO_GL=bogus: MuJoCo's own import would raise; mjgait sets it aside, so --help and
    info work, and render says in one line what to set."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "MUJOCO_GL": "bogus"}
    cmd = [sys.executable, "-c", "import sys; from mjgait.cli import main; sys.exit(main())"]
    ok = subprocess.run(cmd + ["--help"], capture_output=True, text=True, env=env)
    assert ok.returncode == 0 and "usage" in ok.stdout and "Traceback" not in ok.stderr
    bad = subprocess.run(cmd + ["render", str(files["result"]), "--out", str(tmp_path / "v.mp4")],
                         capture_output=True, text=True, env=env)
    lines = [ln for ln in bad.stderr.splitlines() if ln.strip()]
    assert bad.returncode != 0 and len(lines) == 1 and "MUJOCO_GL='bogus'" in lines[0], bad.stderr


def test_a_web_viewer_port_in_use_is_one_line_before_the_banner(tiny_rrd, capsys):
    """Issue 31: with a port taken, `view --web` printed its serving banner, then Rerun's own error."""
    import socket

    rrd = tiny_rrd
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        code = main(["view", str(rrd), "--web", "--port", str(port), "--grpc-port", str(port + 1 if port < 65535 else 1024)])
    cap = capsys.readouterr()
    assert code == 2
    assert "serving" not in cap.out
    lines = [ln for ln in cap.err.splitlines() if ln.strip()]
    assert len(lines) == 1 and f"--port {port} is in use" in lines[0], cap.err


def test_an_interrupted_run_names_what_it_left(tmp_path):
    """Issue 31: after Ctrl-C a study folder holding two new results was said to be 'as it was before this run'."""
    import argparse

    from mjgait.cli import _entries, _kept

    out = tmp_path / "study"
    args = argparse.Namespace(out=out, entries_before=_entries(out))
    assert _kept(args) == f"nothing was written to {out}"
    (out / "JT").mkdir(parents=True)
    (out / "J11").mkdir()
    assert _kept(args) == f"{out} keeps what finished before the interrupt: J11, JT"
    assert _kept(argparse.Namespace(out=out, entries_before=_entries(out))) == f"{out} is as it was before this run"
    (out / "search").mkdir()
    (out / "search" / "checkpoint.pkl").write_bytes(b"x")
    assert "search/checkpoint.pkl holds every finished generation" in _kept(args)
