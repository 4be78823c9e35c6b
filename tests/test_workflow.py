"""Tests of the Snakemake workflow: the config schema refuses bad configs with a message that
names the key, the default and CI configs give a valid DAG (dry run), a --configfile is laid
over the defaults, the workflow's scripts (metrics, table, figures, regression check) work on
small estimate files, and a run killed in the middle of an estimation resumes to the same
metrics."""

from __future__ import annotations

import copy
import csv
import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import jsonschema
import numpy as np
import pytest
import yaml

from cmdea.cli import main

from .conftest import SHORT_TRACK

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = ROOT / "workflow" / "schemas" / "config.schema.yaml"
SCRIPTS = ROOT / "workflow" / "scripts"
CONFIGS = {"default": ROOT / "config" / "config.yaml", "ci": ROOT / "config" / "ci.yaml",
           "line-ci": ROOT / "config" / "line-ci.yaml",
           "line-ci-ideal": ROOT / "config" / "line-ci-ideal.yaml"}
# Loaded after config/config.yaml as the defaults of its `field:` and `line:` sections
# (config.smk).
FIELD_DEFAULTS = ROOT / "config" / "field.yaml"
LINE_DEFAULTS = ROOT / "config" / "line.yaml"


def _load(path: Path) -> dict:
    with open(path) as fh:
        return yaml.safe_load(fh)


@pytest.fixture(scope="module")
def validator():
    schema = _load(SCHEMA)
    return jsonschema.Draft202012Validator(schema)


@pytest.fixture(scope="module")
def default_config() -> dict:
    return _layered("default")


def _merged(base: dict, layer: dict) -> dict:
    """Snakemake's merge of a --configfile over the defaults: mappings key by key, lists and
    values replaced."""
    out = copy.deepcopy(base)
    for key, value in layer.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merged(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _layered(name: str) -> dict:
    """The configuration a study runs with: config/config.yaml, config/field.yaml and
    config/line.yaml with the named file laid over them, the scenario grid replaced whole
    (workflow/rules/config.smk)."""
    base = _merged(_merged(_load(CONFIGS["default"]), _load(FIELD_DEFAULTS)),
                   _load(LINE_DEFAULTS))
    if name == "default":
        return base
    layer = _load(CONFIGS[name])
    out = _merged(base, layer)
    if "scenarios" in layer:
        out["scenarios"] = copy.deepcopy(layer["scenarios"])
    return out


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_shipped_configs_are_valid(validator, name):
    errors = list(validator.iter_errors(_layered(name)))
    assert not errors, [e.message for e in errors]


def _leaves(config: dict, prefix: tuple = ()):
    for key, value in config.items():
        if isinstance(value, dict):
            yield from _leaves(value, (*prefix, key))
        else:
            yield (*prefix, key), value


def test_ci_config_holds_only_what_differs(default_config):
    """config/ci.yaml restates no default: every value outside its own scenario grid differs
    from config/config.yaml's."""
    ci = _load(CONFIGS["ci"])
    for path, value in _leaves({k: v for k, v in ci.items() if k != "scenarios"}):
        node = default_config
        for key in path:
            node = node.get(key, _DELETE) if isinstance(node, dict) else _DELETE
        assert node != value, f"config/ci.yaml restates {'.'.join(path)} = {value!r}"


def test_schema_names_are_the_package_names():
    """The methods and spectra the schema accepts are the package's (cmdea.estimation.METHODS,
    cmdea.irregularity.SPECTRA); the workflow's wildcards take them from there too."""
    from cmdea.estimation import METHODS, START_METHODS
    from cmdea.irregularity import SPECTRA

    schema = _load(SCHEMA)
    defs = schema["$defs"]
    # the paper study's methods: the estimators and the refined fit from gn_continuation
    assert sorted(defs["method"]["enum"]) == sorted([*METHODS, "refined_gn"])
    # the field study's methods: the estimators and robust given a reference pass
    assert sorted(defs["field_method"]["enum"]) == sorted([*METHODS, "robust_ref"])
    assert sorted(defs["paper_E"]["properties"]) == sorted([*METHODS, "refined_gn"])
    field = defs["field"]["properties"]
    assert sorted(field["start_method"]["enum"]) == sorted(START_METHODS)
    assert sorted(defs["scenario"]["properties"]["spectrum"]["enum"]) == sorted(SPECTRA)


def _set(config: dict, path: tuple, value) -> dict:
    out = copy.deepcopy(config)
    node = out
    for key in path[:-1]:
        node = node[key]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return out


_DELETE = object()

BAD = {
    "negative speed": (("scenarios", "baseline", "speed_kmh"), -300, "speed_kmh"),
    "zero speed": (("scenarios", "speed250", "speed_kmh"), 0, "speed_kmh"),
    "unknown spectrum": (("scenarios", "german", "spectrum"), "german-medium", "spectrum"),
    "unknown method": (("scenarios", "noise5", "methods"), ["improved", "ours"], "methods"),
    "negative noise": (("scenarios", "noise1", "noise_level"), -0.01, "noise_level"),
    "no GA seeds": (("ga", "seeds"), 0, "seeds"),
    "bad damage": (("damage",), "11:1.5", "damage"),
    "missing damage": (("damage",), _DELETE, "damage"),
    "missing model_config": (("model_config",), _DELETE, "model_config"),
    "missing scenario speed": (("scenarios", "baseline", "speed_kmh"), _DELETE, "speed_kmh"),
    "misspelt key": (("noise_sed",), 1, "noise_sed"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_schema_refuses_bad_config(validator, default_config, case):
    path, value, key = BAD[case]
    errors = list(validator.iter_errors(_set(default_config, path, value)))
    assert errors, f"{case} was accepted"
    # the key is named in the message (missing, unknown keys) or in the error's path
    assert any(key in e.message or key in [str(p) for p in e.absolute_path] for e in errors)


@pytest.mark.parametrize("case", ["negative speed", "unknown spectrum", "missing damage"])
def test_snakemake_validate_names_the_key(default_config, case):
    from snakemake.exceptions import WorkflowError
    from snakemake.utils import validate

    path, value, key = BAD[case]
    with pytest.raises(WorkflowError) as info:
        validate(_set(default_config, path, value), str(SCHEMA))
    text = str(info.value) + "".join(str(a) for a in info.value.args)
    assert key in text


def _require_snakemake_command() -> None:
    """The test extra brings snakemake: a missing command is a broken environment, a failure
    (not a skip that would hide the workflow's tests)."""
    assert shutil.which("snakemake") is not None, (
        "the snakemake command is not on PATH (pip install -e '.[test]' in the active environment)")


def _snakemake(*args: str) -> subprocess.CompletedProcess:
    _require_snakemake_command()
    return subprocess.run(["snakemake", "--dry-run", "--nolock", "--cores", "2", *args],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_dry_run_succeeds(name):
    args = [] if name == "default" else ["--configfile", str(CONFIGS[name].relative_to(ROOT))]
    result = _snakemake(*args)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]


def test_paper_study_runs_refined_from_both_starts():
    """The CI study: refined is the phased GA's estimate refined (one job with improved, every
    GA seed); refined_gn the refined fit from gn_continuation, one run at the first GA seed (it
    draws no random number), compared with the paper's CMDEA E where the scenario has one; a
    refined fit without improved in its scenario names the improved start."""
    result = _snakemake("--forceall", "--configfile", "config/ci.yaml", "--printshellcmds")
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    lines = output.splitlines()
    gn = [x for x in lines if "cmdea estimate" in x and "refined_gn_seed" in x]
    assert len(gn) == 4 and all("refined_gn_seed1.h5" in x for x in gn)
    assert all("--method refined --start-method gn_continuation" in x for x in gn)
    assert "--save-start results/ci/estimate/noise5/improved_seed3.h5" in output
    assert "results/ci/metrics/noise5/refined_gn.json" in output
    result = _snakemake("--forceall", "--configfile", "config/ci.yaml", "--printshellcmds",
                        "--config", "scenarios={noise5: {methods: [refined, refined_gn]}}")
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    refined = [x for x in output.splitlines()
               if "cmdea estimate" in x and "noise5/refined_seed" in x]
    assert len(refined) == 3
    assert all("--method refined --start-method improved" in x for x in refined)


def test_configfile_is_laid_over_the_defaults():
    """The CI study runs its own four scenarios (not the paper's eight as well) with the
    defaults it does not restate (noise seed, detection threshold, Fig. 4 scenario), and
    --config still changes one scenario of its grid."""
    result = _snakemake("--configfile", "config/ci.yaml", "--printshellcmds",
                        "--config", "scenarios={noise5: {noise_level: 0.07}}")
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    assert "results/ci/estimate/noise5/refined_seed3.h5" in output
    assert "results/ci/figures/fig4.png" in output
    assert "--level 0.07 --seed 1" in output and "--threshold 0.05" in output
    assert "speed250" not in output and "noise10" not in output
    assert "results/estimate/" not in output


def test_dry_run_refuses_negative_speed_naming_the_key():
    result = _snakemake("--config", "scenarios={baseline: {speed_kmh: -5}}")
    output = result.stdout + result.stderr
    assert result.returncode != 0
    assert "speed_kmh" in output and "Error validating config file" in output
    assert "rule estimate" not in output  # refused before any job is planned


def test_dry_run_reads_numbers_given_on_the_command_line():
    result = _snakemake("--config", "scenarios={noise5: {noise_level: 0.06}}", "--printshellcmds")
    assert result.returncode == 0, result.stderr[-3000:]
    assert "--level 0.06" in result.stdout + result.stderr


# ------------------------------------------------------------ scripts on small estimate files
N_UNITS = 20
TRUTH = np.zeros(N_UNITS)
TRUTH[[2, 3]] = 0.4
TRUTH[11] = 0.7
TRUTH[18] = 1.0


def _write_estimate(path: Path, estimate: np.ndarray, seed: int, method: str) -> None:
    """An EST.h5 in the layout of ``cmdea estimate`` (small, for the scripts only)."""
    n_phases = 1 if method == "regular" else N_UNITS // 2
    history = np.full((n_phases, 11), np.nan)
    history[:, 0] = 10.0
    history[0] = np.geomspace(10.0, 0.1, 11)
    if method == "regular":
        phases = np.array([[1, N_UNITS]])
    else:
        phases = np.array([[2 * k + 1, 2 * k + 2] for k in range(n_phases)])
    with h5py.File(path, "w") as fh:
        grp = fh.create_group("estimate")
        grp["damage"] = estimate
        grp["true_damage"] = TRUTH
        hist = grp.create_group("history")
        hist["best_objective"] = history
        hist["best_objective"].attrs["units"] = "m^2/s^4"
        hist["phase_units"] = phases
        fh.attrs.update(method=method, seed=seed, wall_time_s=10.0 + seed,
                        n_forward_evaluations=500, speed_kmh=300.0, spectrum="china",
                        noise_level=0.0)


def _run(script: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPTS / script), *args], capture_output=True,
                          text=True, timeout=120)


@pytest.fixture(scope="module")
def metrics_files(tmp_path_factory) -> dict[str, Path]:
    """metrics.py output for two methods, three GA seeds each."""
    tmp = tmp_path_factory.mktemp("metrics")
    offsets = {"improved": (0.01, 0.03, 0.02), "regular": (0.05, 0.08, 0.06)}
    out = {}
    for method, errors in offsets.items():
        files = []
        for seed, error in enumerate(errors, start=1):
            path = tmp / f"{method}_seed{seed}.h5"
            _write_estimate(path, np.clip(TRUTH + error, 0, 1), seed, method)
            files.append(str(path))
        out[method] = tmp / f"{method}.json"
        result = _run("metrics.py", "--scenario", "baseline", "--method", method,
                      "--paper-E", "8.102e-4", "--speed", "300", "--spectrum", "china",
                      "--noise-level", "0", "-o", str(out[method]), *files)
        assert result.returncode == 0, result.stderr
    return out


def test_metrics_medians_and_median_run(metrics_files):
    data = json.loads(metrics_files["improved"].read_text())
    assert data["n_seeds"] == 3 and data["E_paper"] == pytest.approx(8.102e-4)
    # an error of 0.02 on every unit but the one with d = 1: E = sqrt(19 * 0.02^2) / 20
    assert data["median"]["E"] == pytest.approx(np.sqrt(19 * 0.02**2) / N_UNITS)
    assert data["runs"][data["median_run"]]["seed"] == 3
    assert data["median"]["wall_time_s"] == pytest.approx(12.0)


def test_refined_run_is_charged_with_its_start(metrics_files, tmp_path):
    improved = sorted(str(p) for p in metrics_files["improved"].parent.glob("improved_seed*.h5"))
    refined = []
    for seed in (1, 2, 3):
        path = tmp_path / f"refined_seed{seed}.h5"
        _write_estimate(path, TRUTH, seed, "refined")
        refined.append(str(path))
    out = tmp_path / "refined.json"
    result = _run("metrics.py", "--scenario", "baseline", "--method", "refined", "--speed", "300",
                  "--spectrum", "china", "--noise-level", "0", "--starts", *reversed(improved),
                  "-o", str(out), "--", *refined)
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    assert data["median"]["E"] == 0.0
    # each run's own 10 + seed seconds plus its start's 10 + seed seconds
    assert [r["wall_time_s"] for r in data["runs"]] == [22.0, 24.0, 26.0]
    assert data["runs"][0]["start_file"].endswith("improved_seed1.h5")


def test_summary_table_has_exactly_the_columns(metrics_files, tmp_path):
    csv_path, md_path = tmp_path / "metrics.csv", tmp_path / "metrics.md"
    result = _run("summarize.py", str(metrics_files["improved"]), str(metrics_files["regular"]),
                  "--csv", str(csv_path), "--md", str(md_path))
    assert result.returncode == 0, result.stderr
    with open(csv_path, newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["scenario", "method", "E", "E_paper", "max_abs_error", "precision",
                       "recall", "wall_time_s"]
    assert [r[:2] for r in rows[1:]] == [["baseline", "improved"], ["baseline", "regular"]]
    assert md_path.read_text().startswith("| scenario | method | E |")


def test_figures_are_written(metrics_files, tmp_path):
    outputs = [tmp_path / "fig8.png", tmp_path / "fig8.pdf"]
    result = _run("plot_estimates.py", str(metrics_files["improved"]),
                  str(metrics_files["regular"]), "-o", *map(str, outputs))
    assert result.returncode == 0, result.stderr
    conv = tmp_path / "fig7a.png"
    result = _run("plot_convergence.py", str(metrics_files["improved"]), "-o", str(conv))
    assert result.returncode == 0, result.stderr
    for path in [*outputs, conv]:
        assert path.stat().st_size > 1000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig7a.png", "fig8.pdf", "fig8.png"]


def test_failed_figure_leaves_no_file(tmp_path):
    bad = tmp_path / "missing.json"
    result = _run("plot_estimates.py", str(bad), "-o", str(tmp_path / "fig.png"))
    assert result.returncode != 0
    assert list(tmp_path.iterdir()) == []


def test_signal_figure_of_a_simulated_and_a_measured_file(tmp_path):
    """Fig. 4 takes the truth from /track of a simulated file and from /truth of a measured
    one (which has no /track); a file without a truth is refused in one line, no figure."""
    cfg = tmp_path / "short.yaml"
    cfg.write_text(yaml.safe_dump(SHORT_TRACK))
    sim, meas = tmp_path / "sim.h5", tmp_path / "meas.h5"
    assert main(["simulate", "--config", str(cfg), "--damage", "4:0.5", "--seed", "3",
                 "-o", str(sim)]) == 0
    assert main(["measure", str(sim), "--noise-level", "0.05", "--seed", "1",
                 "-o", str(meas)]) == 0
    for source in (sim, meas):
        out = tmp_path / f"fig4_{source.stem}.png"
        result = _run("plot_signal.py", str(source), "-o", str(out))
        assert result.returncode == 0, result.stderr
        assert out.stat().st_size > 1000
    blind = tmp_path / "blind.h5"
    blind.write_bytes(meas.read_bytes())
    with h5py.File(blind, "a") as fh:
        del fh["truth"]
    result = _run("plot_signal.py", str(blind), "-o", str(tmp_path / "blind.png"))
    assert result.returncode == 2 and "no truth" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "blind.png").exists()


# ---------------------------------------------------------------------- regression check
COLUMNS = "scenario,method,E,E_paper,max_abs_error,precision,recall,wall_time_s"


def _table(path: Path, rows: list[str]) -> Path:
    path.write_text("\n".join([COLUMNS, *rows]) + "\n")
    return path


@pytest.mark.parametrize(
    ("new_row", "status"),
    [
        ("baseline,improved,1.0e-3,8.1e-4,0.05,1,1,9", 0),  # the same
        ("baseline,improved,5.0e-4,8.1e-4,0.02,1,1,9", 0),  # better
        ("baseline,improved,1.3e-3,8.1e-4,0.05,1,1,9", 0),  # within 1.25 E + 2e-4
        ("baseline,improved,1.5e-3,8.1e-4,0.05,1,1,9", 1),  # E worse
        ("baseline,improved,1.0e-3,8.1e-4,0.08,1,1,9", 1),  # max_abs_error worse
        ("baseline,improved,1.0e-3,8.1e-4,0.05,0.8,1,9", 1),  # precision dropped
        ("baseline,improved,1.0e-3,8.1e-4,0.05,1,0.75,9", 1),  # recall dropped
        ("baseline,refined,1.0e-3,8.1e-4,0.05,1,1,9", 1),  # the reference row is missing
    ],
)
def test_check_metrics(tmp_path, new_row, status):
    ref = _table(tmp_path / "ref.csv", ["baseline,improved,1.0e-3,8.1e-4,0.05,1,1,10"])
    new = _table(tmp_path / "new.csv", [new_row])
    result = subprocess.run([sys.executable, str(ROOT / "tests/regression/check_metrics.py"),
                             str(ref), str(new)], capture_output=True, text=True, timeout=60)
    assert result.returncode == status, result.stdout + result.stderr


def test_check_metrics_against_the_paper(tmp_path):
    table = _table(tmp_path / "t.csv", ["baseline,improved,1.0e-3,8.1e-4,0.05,1,1,10",
                                        "baseline,regular,3.0e-3,2.1e-3,0.1,1,1,10"])
    script = str(ROOT / "tests/regression/check_metrics.py")
    result = subprocess.run([sys.executable, script, str(table), "--paper"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1 and "baseline/improved" in result.stdout
    assert "baseline/regular: E" not in result.stdout  # the regular GA is reported, not bound


def _check(*tables: Path, paper: bool = False) -> subprocess.CompletedProcess:
    args = [sys.executable, str(ROOT / "tests/regression/check_metrics.py"), *map(str, tables)]
    return subprocess.run(args + (["--paper"] if paper else []), capture_output=True, text=True,
                          timeout=60)


@pytest.mark.parametrize(("new_E", "status"), [("1.3e-6", 0), ("2.0e-6", 1), ("2.0e-4", 1)])
def test_check_metrics_is_relative_per_row(tmp_path, new_E, status):
    """A refined row with E = 1e-6 may not get twice, let alone 200 times, worse (the former
    bound, 1.25 E + 2e-4, passed both)."""
    ref = _table(tmp_path / "ref.csv", ["baseline,refined,1.0e-6,8.1e-4,1.0e-4,1,1,10"])
    new = _table(tmp_path / "new.csv", [f"baseline,refined,{new_E},8.1e-4,1.0e-4,1,1,10"])
    assert _check(ref, new).returncode == status


def test_check_metrics_paper_gates_the_refined_estimator_only(tmp_path):
    rows = ["baseline,improved,1.0e-3,8.1e-4,0.05,1,1,10",
            "baseline,regular,3.0e-3,2.1e-3,0.1,1,1,10"]
    meets = _check(_table(tmp_path / "a.csv", [*rows, "baseline,refined,1e-6,8.1e-4,0,1,1,9"]),
                   paper=True)
    assert meets.returncode == 0, meets.stdout
    assert "baseline/improved (the paper's method, not gated): E = 1.0000e-03 misses" \
        in meets.stdout
    misses = _check(_table(tmp_path / "b.csv", [*rows, "baseline,refined,1e-3,8.1e-4,0,1,1,9"]),
                    paper=True)
    assert misses.returncode == 1 and "WORSE baseline/refined: E" in misses.stdout


def test_committed_reference_matches_the_ci_config():
    """The reference holds one row per scenario and method of config/ci.yaml."""
    with open(ROOT / "tests" / "regression" / "ci_metrics.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert ",".join(rows[0]) == COLUMNS
    ci = _load(CONFIGS["ci"])
    expected = {(name, m) for name, s in ci["scenarios"].items() for m in s["methods"]}
    assert {(r[0], r[1]) for r in rows[1:]} == expected


# ------------------------------------------------------------ a run killed mid-estimation
# One scenario, one method, one GA seed on the CI short track: a few seconds of estimation.
TINY = {
    "model_config": "config/ci-model.yaml",
    "results": "results",
    "damage": "3:0.4,12:0.7",
    "ga": {"seeds": 1, "generations": 8},
    "scenarios": {"baseline": {"speed_kmh": 300, "spectrum": "china", "noise_level": 0.0,
                               "methods": ["improved"]}},
    "figures": {"signal": None, "speeds": [], "spectra": [], "noise": []},
}
TINY_ESTIMATE = Path("results/estimate/baseline/improved_seed1.h5")
TINY_TABLE = Path("results/summary/metrics.csv")


def _tiny_workflow(directory: Path) -> Path:
    """A copy of the workflow (Snakefile, rules, scripts, configs, default profile, the example
    campaigns' recipes it reads) with the tiny study as its --configfile."""
    _require_snakemake_command()
    directory.mkdir()
    shutil.copy(ROOT / "Snakefile", directory)
    for sub in ("workflow", "config", "profiles", "examples"):
        shutil.copytree(ROOT / sub, directory / sub,
                        ignore=shutil.ignore_patterns("__pycache__"))
    (directory / "tiny.yaml").write_text(yaml.safe_dump(TINY))
    return directory


def _run_tiny(directory: Path, **kwargs) -> subprocess.Popen:
    # the default profile (picked up from the copy) sets --rerun-incomplete
    return subprocess.Popen(["snakemake", str(TINY_TABLE), "--cores", "1", "--configfile",
                             "tiny.yaml"], cwd=directory, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, **kwargs)


def _estimation_pids(directory: Path) -> list[int]:
    """Processes running `cmdea estimate` for the tiny study in ``directory``."""
    pids = []
    for proc in Path("/proc").iterdir():
        try:
            argv = (proc / "cmdline").read_bytes().split(b"\0")
            cwd = os.readlink(proc / "cwd")
        except (OSError, ValueError):
            continue
        words = [a.decode(errors="replace") for a in argv]
        if cwd == str(directory) and "estimate" in words and any("cmdea" in w for w in words):
            pids.append(int(proc.name))
    return pids


def _table_without_times(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return [{k: v for k, v in row.items() if k != "wall_time_s"}
                for row in csv.DictReader(fh)]


@pytest.fixture(scope="module")
def uninterrupted_table(tmp_path_factory) -> list[dict]:
    directory = _tiny_workflow(tmp_path_factory.mktemp("uninterrupted") / "wf")
    run = _run_tiny(directory)
    _, err = run.communicate(timeout=600)
    assert run.returncode == 0, err[-3000:]
    return _table_without_times(directory / TINY_TABLE)


@pytest.mark.skipif(not Path("/proc/self/cmdline").exists(), reason="needs /proc (Linux)")
def test_run_killed_mid_estimation_resumes_to_the_same_metrics(tmp_path, uninterrupted_table):
    """Snakemake and its jobs (one process group) are killed with SIGKILL, as by a lost node
    or the OOM killer (nothing can clean up), while `cmdea estimate` runs; the estimate is not
    there, nothing half-written is, and after `snakemake --unlock` the rerun ends with the
    metrics of the uninterrupted run."""
    directory = _tiny_workflow(tmp_path / "wf")
    run = _run_tiny(directory, start_new_session=True)
    deadline = time.monotonic() + 300
    while not _estimation_pids(directory):
        assert run.poll() is None, f"the run ended before its estimation: {run.stderr.read()}"
        assert time.monotonic() < deadline, "no estimation started"
        time.sleep(0.05)
    time.sleep(1.0)  # into the estimation (its start-up alone takes longer)
    assert not (directory / TINY_ESTIMATE).exists(), "the estimation ended before the kill"
    os.killpg(run.pid, signal.SIGKILL)
    run.communicate(timeout=120)
    deadline = time.monotonic() + 30
    while _estimation_pids(directory):
        assert time.monotonic() < deadline, "the estimation outlived the kill"
        time.sleep(0.1)

    results = directory / "results"
    assert not (directory / TINY_ESTIMATE).exists()
    assert not (directory / TINY_TABLE).exists()
    assert not [p for p in results.rglob("*") if p.name.endswith(".tmp")]

    # what the README says to do after a hard kill: remove the lock the killed run left, rerun
    unlock = subprocess.run(["snakemake", "--unlock", "--configfile", "tiny.yaml"],
                            cwd=directory, capture_output=True, text=True, timeout=300)
    assert unlock.returncode == 0, unlock.stderr[-3000:]
    rerun = _run_tiny(directory)
    _, err = rerun.communicate(timeout=600)
    assert rerun.returncode == 0, err[-3000:]
    assert _table_without_times(directory / TINY_TABLE) == uninterrupted_table
    assert not [p for p in results.rglob("*") if p.name.endswith(".tmp")]


# ------------------------------------------------------------------------------- field study
def _field_script(name: str):
    """A field-study script of workflow/scripts as a module (they import their siblings)."""
    import importlib

    sys.path.insert(0, str(SCRIPTS))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(SCRIPTS))


def test_field_grid_validates_and_names_model_parameters(default_config):
    """The default field grid has the issue's scenarios, and every truth entry resolves to a
    model the package accepts (factors against the nominal model)."""
    field = default_config["field"]
    scenarios = field["scenarios"]
    assert {"ideal", "pads_m20", "pads_m10", "pads_p10", "pads_p20", "mortar_m10", "mortar_p10",
            "primary_m10", "primary_p10", "carbody_p10", "speed_m05", "speed_p05", "profile01",
            "profile03", "leadin", "lowpass", "field"} <= set(scenarios)
    assert "regular" in scenarios["ideal"]["methods"]
    assert all("regular" not in s.get("methods", field["methods"])
               for n, s in scenarios.items() if n != "ideal")
    truth = _field_script("field_truth")
    for name, scenario in scenarios.items():
        config = truth.truth_config(str(ROOT / "config" / "model.yaml"),
                                    scenario.get("truth", {}), name, 11)
        assert name in str(config) or not scenario.get("truth"), name
    pads = truth.truth_config(str(ROOT / "config" / "model.yaml"),
                              scenarios["pads_p10"]["truth"], "pads_p10", 11)
    assert pads["rail_pad"]["stiffness"]["value"] == pytest.approx(6.6e7)
    field_cfg = truth.truth_config(str(ROOT / "config" / "model.yaml"),
                                   scenarios["field"]["truth"], "field", 11)
    assert field_cfg["variability"]["seed"] == 11
    assert field_cfg["irregularity"]["roughness"]["value"] == "iso3095"


def test_field_truth_refuses_an_unknown_parameter():
    truth = _field_script("field_truth")
    with pytest.raises(ValueError, match="truth.rail_pad.stifness"):
        truth.truth_config(str(ROOT / "config" / "model.yaml"),
                           {"rail_pad": {"stifness": {"factor": 1.1}}}, "bad", 1)


FIELD_BAD = {
    "no realisations": (("field", "realisations"), 0, "realisations"),
    "unknown measure option": (("field", "scenarios", "lowpass", "measure"),
                               {"lowpass_hz": 2000, "noise_lvl": 0.01}, "noise_lvl"),
    "negative lead-in": (("field", "scenarios", "leadin", "lead_in_m"), -5, "lead_in_m"),
    "zero factor": (("field", "scenarios", "pads_p10", "truth"),
                    {"rail_pad": {"stiffness": {"factor": 0}}}, "stiffness"),
    "negative profile error": (("field", "scenarios", "profile03", "measure"),
                               {"profile_error_mm": -0.3}, "profile_error_mm"),
    "negative scatter cov": (("field", "scenarios", "field", "truth", "variability"),
                             {"rail_pad.stiffness": {"cov": -0.1, "correlation_length_m": 0.65}},
                             "cov"),
    "unknown method": (("field", "methods"), ["improved", "ours"], "methods"),
    "unknown start method": (("field", "start_method"), "random", "start_method"),
    "misspelt scenario key": (("field", "scenarios", "ideal", "mesure"), {}, "mesure"),
    "degree above 1": (("field", "damage", "degree"), [0.1, 1.5], "degree"),
}


@pytest.mark.parametrize("case", sorted(FIELD_BAD))
def test_schema_refuses_bad_field_entry(validator, default_config, case):
    path, value, key = FIELD_BAD[case]
    errors = list(validator.iter_errors(_set(default_config, path, value)))
    assert errors, f"{case} was accepted"
    assert any(key in e.message or key in [str(p) for p in e.absolute_path]
               or key in str(e.instance) for e in errors)


def test_field_dry_run_on_the_ci_variant():
    """The CI variant's field DAG: its three scenarios, one realisation, the reduced GA, every
    method in every scenario, refined and robust starting from gn_continuation in their own
    jobs (field.start_method), regular only in the ideal scenario."""
    result = _snakemake("field", "--forceall", "--configfile", "config/ci.yaml", "--printshellcmds")
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    assert "results/ci/field/summary.csv" in output
    assert "results/ci/field/estimate/pads_p10/improved_r1.h5" in output
    refined = next(x for x in output.splitlines()
                   if "-o results/ci/field/estimate/pads_p10/refined_r1.h5" in x)
    assert "--method refined" in refined and "--start-method gn_continuation" in refined
    assert "--start " not in output and "--save-start" not in output
    assert "results/ci/field/estimate/ideal/regular_r1.h5" in output
    assert "estimate/field/regular" not in output and "mortar_m10" not in output
    assert "--generations 30" in output and "--lead-in-m 65" in output
    assert "--noise-level 0.05 --lowpass-hz 2000" in output
    assert "results/ci/estimate/" not in output  # the paper's study is not part of it
    # robust and robust_ref start from gn_continuation; robust_ref gets the reference pass:
    # the same truth file, healthy (no --damage), at field.reference.speed_kmh, with the same
    # profile seed and lead-in, measured with its own seed
    for method in ("robust", "robust_ref"):
        line = next(x for x in output.splitlines()
                    if f"-o results/ci/field/estimate/field/{method}_r1.h5" in x)
        assert "--method robust" in line and "--start-method gn_continuation" in line
        assert ("--reference results/ci/field/reference/field_r1.h5" in line) == (
            method == "robust_ref")
    improved = next(x for x in output.splitlines()
                    if "-o results/ci/field/estimate/field/improved_r1.h5" in x)
    assert "--method improved" in improved and "--start-method" not in improved
    reference = next(x for x in output.splitlines()
                     if "-o results/ci/field/reference_simulate/field_r1.h5" in x)
    assert "--config results/ci/field/truth/field_r1.yaml --speed 250" in reference
    assert "--seed 10 --lead-in-m 65" in reference and "--damage" not in reference
    assert "--seed 14 -o results/ci/field/reference/field_r1.h5" in output
    # the truth pass runs on past the estimator's (an odometer reading slow needs it)
    assert "--end-margin-m 1.95" in output


def test_field_dry_run_with_the_improved_start():
    """field.start_method improved: refined and improved of a realisation from one job (the
    refined fit saving the GA's estimate), robust and robust_ref from that estimate."""
    result = _snakemake("field", "--forceall", "--configfile", "config/ci.yaml", "--config",
                        "field={start_method: improved}", "--printshellcmds")
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    refined = next(x for x in output.splitlines()
                   if "-o results/ci/field/estimate/pads_p10/refined_r1.h5" in x)
    assert "--method refined" in refined
    assert "--save-start results/ci/field/estimate/pads_p10/improved_r1.h5" in refined
    for method in ("robust", "robust_ref"):
        line = next(x for x in output.splitlines()
                    if f"-o results/ci/field/estimate/field/{method}_r1.h5" in x)
        assert "--start results/ci/field/estimate/field/improved_r1.h5" in line
    assert "--start-method" not in output


def test_field_default_grid_leaves_the_phased_ga_to_the_ideal_scenario():
    """config/field.yaml: refined and robust from gn_continuation; improved and regular (the
    paper's GAs) only in the ideal scenario."""
    result = _snakemake("field", "--forceall", "--printshellcmds")
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    improved = [x for x in output.splitlines()
                if "cmdea estimate" in x and "--method improved" in x]
    assert improved and all("results/field/measure/ideal_r" in x for x in improved)
    assert "results/field/estimate/pads_p10/refined_r1.h5" in output
    assert "--start " not in output and "--save-start" not in output


def test_field_dry_run_refuses_an_unknown_selected_scenario():
    result = _snakemake("field", "--configfile", "config/ci.yaml", "--config",
                        "field={select: [ideal, nope]}")
    output = result.stdout + result.stderr
    assert result.returncode != 0
    assert "field.select: 'nope' is not a field scenario" in output


def test_field_damage_draw_is_deterministic_and_in_range():
    damage = _field_script("field_damage")
    for seed in range(200):
        defects = damage.draw_pattern(np.random.default_rng(seed), 100, (3, 6), (1, 3),
                                      (0.1, 1.0), 3)
        again = damage.draw_pattern(np.random.default_rng(seed), 100, (3, 6), (1, 3),
                                    (0.1, 1.0), 3)
        assert defects == again
        assert 3 <= len(defects) <= 6
        for d in defects:
            assert 1 <= d["length_units"] <= 3 and 0.1 <= d["degree"] <= 1.0
            assert 1 <= d["first_unit"] and d["first_unit"] + d["length_units"] - 1 <= 100
        for a, b in zip(defects, defects[1:], strict=False):
            assert b["first_unit"] - (a["first_unit"] + a["length_units"]) >= 3
    spec = damage.damage_spec(defects)
    assert len(spec.split(",")) == sum(d["length_units"] for d in defects)


def test_field_damage_script_records_the_draw(tmp_path):
    out, spec = tmp_path / "r1.json", tmp_path / "r1.txt"
    args = ["--seed", "13", "--units", "20", "--count", "1", "3", "--length-units", "1", "3",
            "--degree", "0.1", "1", "--gap-units", "3"]
    result = _run("field_damage.py", *args, "-o", str(out), "--spec", str(spec))
    assert result.returncode == 0, result.stderr
    record = json.loads(out.read_text())
    assert record["seed"] == 13 and spec.read_text().strip() == record["spec"]
    again = tmp_path / "again.json"
    assert _run("field_damage.py", *args, "-o", str(again)).returncode == 0
    assert json.loads(again.read_text()) == record
    crowded = _run("field_damage.py", *args[:4], "--count", "9", "9", *args[7:],
                   "-o", str(tmp_path / "no.json"))
    assert crowded.returncode == 2 and "--count" in crowded.stderr
    assert not (tmp_path / "no.json").exists()


def test_field_metrics_and_summary_on_small_estimates(tmp_path):
    """field_metrics.py and field_summary.py on two realisations: the false alarms and the km
    of healthy track summed, E's median, and the columns of the table."""
    files = []
    for seed, offset in ((1, 0.0), (2, 0.1)):
        estimate = TRUTH.copy()
        estimate[0] = offset  # a false alarm in realisation 2 only (unit 1 is healthy)
        path = tmp_path / f"refined_r{seed}.h5"
        _write_estimate(path, estimate, seed, "refined")
        files.append(str(path))
    metrics = tmp_path / "refined.json"
    result = _run("field_metrics.py", "--scenario", "pads_p10", "--method", "refined",
                  "--unit-length-m", "0.65", "-o", str(metrics), "--", *files)
    assert result.returncode == 0, result.stderr
    runs = json.loads(metrics.read_text())["runs"]
    assert [r["false_alarms"] for r in runs] == [0, 1]
    assert runs[0]["healthy_km"] == pytest.approx(16 * 0.65 / 1000)
    out = {k: tmp_path / f"s.{k}" for k in ("csv", "md", "pod")}
    result = _run("field_summary.py", str(metrics), "--pod-bins", "0.1", "0.5", "1.0",
                  "--csv", str(out["csv"]), "--md", str(out["md"]), "--pod", str(out["pod"]))
    assert result.returncode == 0, result.stderr
    with open(out["csv"], newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 1 and rows[0]["realisations"] == "2"
    assert int(rows[0]["false_alarms"]) == 1
    assert float(rows[0]["healthy_km"]) == pytest.approx(2 * 16 * 0.65 / 1000)
    assert float(rows[0]["E"]) == pytest.approx(0.5 * 0.1 / N_UNITS)  # median of 0, 0.005
    assert {"d90", "d90_empirical", "bias", "rms", "coverage", "wall_time_s", "E_q10",
            "E_q90"} <= set(rows[0])
    assert out["md"].read_text().startswith("| scenario | method | realisations | E |")


# ---------------------------------------------------------------------------------- the line
def test_line_dry_run_on_the_ci_variant():
    """config/line-ci.yaml: the 100 m example campaign made from its recipe, each inspection
    imported with the registration, split by the checkpoint into segments of 4 estimated
    slabs sharing 1, under results/ci/line."""
    result = _snakemake("line", "--forceall", "--configfile", "config/line-ci.yaml",
                        "--printshellcmds")
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    assert ("python examples/line/make_campaign.py examples/line/line-100m.yaml"
            " -o results/ci/line/campaign") in output
    for name in ("2027-03", "2027-09"):
        imported = next(x for x in output.splitlines()
                        if "cmdea import" in x and f"-o results/ci/line/records/{name}.h5" in x)
        assert f"--acceleration results/ci/line/campaign/{name}/acceleration.csv.gz" in imported
        assert f"--layout results/ci/line/campaign/{name}/layout.csv" in imported
        assert "--register-window-m 60" in imported and "--config config/model.yaml" in imported
        assert (f"cmdea line split results/ci/line/records/{name}.h5"
                " --config config/model.yaml --segment-slabs 4 --overlap-slabs 1"
                f" -o results/ci/line/segments/{name}") in output
    assert "checkpoint line_split" in output
    assert "results/line/" not in output  # the 1 km example is not part of it


def test_line_default_is_the_1km_example():
    result = _snakemake("line", "--forceall", "--printshellcmds")
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    assert "examples/line/line-1km.yaml -o results/line/campaign" in output
    assert "--segment-slabs 10 --overlap-slabs 2" in output


def test_line_dry_run_on_a_campaign_of_ones_own_files():
    """A campaign named by its files (here the committed 100 m example's): no campaign job,
    cmdea import of the named files with the unit given, the truth where it is named."""
    files = "examples/line/campaign-100m/{}/"
    inspections = ", ".join(
        f"{{name: {n}, acceleration: {files.format(n)}acceleration.csv.gz, positions: "
        f"{files.format(n)}positions.csv, profile: {files.format(n)}profile.csv"
        + (f", truth: {files.format(n)}truth.csv, acceleration_unit: m/s2}}" if n == "a"
           else "}")
        for n in ("a", "b"))
    # the directories are named 2027-03 and 2027-09: map a and b onto them
    inspections = inspections.replace("campaign-100m/a/", "campaign-100m/2027-03/").replace(
        "campaign-100m/b/", "campaign-100m/2027-09/")
    result = _snakemake("line", "--forceall", "--configfile", "config/line-ci.yaml", "--config",
                        f"line={{recipe: null, inspections: [{inspections}]}}",
                        "--printshellcmds")
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    assert "make_campaign" not in output
    imported = next(x for x in output.splitlines()
                    if "cmdea import" in x and "-o results/ci/line/records/a.h5" in x)
    assert "examples/line/campaign-100m/2027-03/acceleration.csv.gz" in imported
    assert "--acceleration-unit m/s2" in imported and "--layout" not in imported
    assert "results/ci/line/figures/compare_a_b.png" in output


@pytest.mark.parametrize(
    ("setting", "message"),
    [("line={overlap_slabs: 4}",
      "line.overlap_slabs: 4 must be below line.segment_slabs (4)"),
     ("line={recipe: null}", "line.inspections: null needs line.recipe"),
     ("line={compare: [2027-03, 2026-01]}", "line.compare: '2026-01' is not an inspection"),
     ("line={inspections: [{name: site1}]}", "line.inspections[0].acceleration: missing")],
)
def test_line_dry_run_refuses_a_bad_line_config_in_one_line(setting, message):
    result = _snakemake("line", "--configfile", "config/line-ci.yaml", "--config", setting)
    output = result.stdout + result.stderr
    assert result.returncode != 0
    assert message in output, output[-2000:]
    assert sum(message in line for line in output.splitlines()) >= 1
    assert "cmdea import" not in output  # refused before any job is planned


@pytest.mark.parametrize(
    ("path", "value", "key"),
    [(("line", "segment_slabs"), 0, "segment_slabs"),
     (("line", "method"), "ours", "method"),
     (("line", "inspections"), [{"name": "a", "acceleration_unit": "mg"}], "acceleration_unit"),
     (("line", "segment_slab"), 4, "segment_slab")],
)
def test_schema_refuses_bad_line_entry(validator, path, value, key):
    config = _layered("line-ci")
    errors = list(validator.iter_errors(_set(config, path, value)))
    assert errors, f"{path} = {value!r} was accepted"
    assert any(key in e.message or key in [str(p) for p in e.absolute_path] for e in errors)


def _make_campaign():
    spec = importlib.util.spec_from_file_location(
        "make_campaign", ROOT / "examples" / "line" / "make_campaign.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", ["line-100m", "line-100m-ideal", "line-300m", "line-1km"])
def test_example_recipes_read_and_their_truth_is_a_model(name, tmp_path):
    """Every example recipe is read, its truth model is one the package accepts (the line's
    slabs, the logger's rate, the scatter with its seed), and truth.csv lists every estimated
    unit along the chainage with the recipe's degrees."""
    from cmdea.config import model_parameters

    make = _make_campaign()
    recipe = make.read_recipe(str(ROOT / "examples" / "line" / f"{name}.yaml"))
    geometry = make.line_geometry(recipe, str(ROOT / "config" / "model.yaml"))
    assert geometry["slabs"] == recipe["estimated_slabs"] + 6
    truth = make.truth_model(recipe, str(ROOT / "config" / "model.yaml"), geometry)
    assert truth["geometry"]["slabs"]["value"] == geometry["slabs"]
    if recipe.get("variability"):
        assert truth["variability"]["seed"] == recipe["seeds"]["scatter"]
    else:
        assert "variability" not in truth
    assert model_parameters(truth).geometry.n_estimated == recipe["estimated_slabs"] * 10
    degrees = make.inspection_degrees(recipe, geometry)
    assert len(degrees) == 2 and degrees[0] != degrees[1]  # a defect grew
    assert all(0.3 <= d <= 0.9 for d in degrees[0].values())
    make.write_truth(tmp_path / "truth.csv", degrees[1], geometry, recipe["chainage_origin_m"])
    rows = list(csv.DictReader(open(tmp_path / "truth.csv")))
    assert len(rows) == recipe["estimated_slabs"] * 10
    assert float(rows[0]["chainage_from_m"]) == recipe["chainage_origin_m"] + 5 * 6.5
    assert all(float(a["chainage_to_m"]) == float(b["chainage_from_m"])
               for a, b in zip(rows, rows[1:], strict=False))
    flagged = {i + 1 for i, r in enumerate(rows) if float(r["degree"]) > 0}
    assert flagged == set(degrees[1])


@pytest.mark.parametrize(
    ("change", "message"),
    [({"estimated_slabs": 0}, "estimated_slabs: 0 is outside"),
     ({"measure": {"noise": 0.01}}, "measure.noise: not a cmdea measure option"),
     ({"speed_kmh": "fast"}, "speed_kmh: 'fast' is not a number"),
     ({"defects": [{"units": [9999], "degree": 0.5}]}, "defects[0].units: 9999 is outside")],
)
def test_make_campaign_refuses_a_bad_recipe_in_one_line(tmp_path, change, message):
    recipe = _load(ROOT / "examples" / "line" / "line-100m.yaml")
    recipe.update(change)
    path = tmp_path / "recipe.yaml"
    path.write_text(yaml.safe_dump(recipe))
    result = subprocess.run([sys.executable, str(ROOT / "examples" / "line" / "make_campaign.py"),
                             str(path), "-o", str(tmp_path / "out")], cwd=ROOT,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and message in result.stderr
    assert not (tmp_path / "out").exists()


def test_line_summary_against_the_truth(tmp_path):
    """The summary counts false alarms, misses of d >= 0.2 and the intervals' coverage
    against the answer key, and refuses a table without a column naming it."""
    truth = tmp_path / "truth.csv"
    table = tmp_path / "map.csv"
    true = [0.0, 0.6, 0.0, 0.3, 0.0]
    degree = [0.0, 0.55, 0.2, 0.01, 0.0]
    flagged = [False, True, True, False, False]
    with open(truth, "w") as fh:
        fh.write("chainage_from_m,chainage_to_m,slab,unit,degree\n")
        for k, d in enumerate(true):
            fh.write(f"{12032.5 + 0.65 * k:.3f},{12033.15 + 0.65 * k:.3f},6,{k + 1},{d}\n")
    with open(table, "w") as fh:
        fh.write("chainage_from_m,chainage_to_m,slab,unit,line_unit,degree,interval_low,"
                 "interval_high,flagged,segment,overlap_agrees\n")
        for k, (d, f) in enumerate(zip(degree, flagged, strict=True)):
            fh.write(f"{12032.5 + 0.65 * k:.3f},{12033.15 + 0.65 * k:.3f},6,{k + 1},{k + 1},"
                     f"{d},{d - 0.1},{d + 0.1},{f},1,\n")
    out = tmp_path / "summary.csv"
    command = [sys.executable, str(SCRIPTS / "line_summary.py"), "--map", f"a={table}",
               "--truth", f"a={truth}", "--threshold", "0.05", "--method", "robust",
               "--csv", str(out), "--md", str(tmp_path / "summary.md")]
    result = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    row = next(csv.DictReader(open(out)))
    assert (int(row["units"]), int(row["flagged"]), int(row["false_alarms"])) == (5, 2, 1)
    assert int(row["misses_d02"]) == 1 and int(row["damaged_units"]) == 2
    assert float(row["coverage"]) == pytest.approx(3 / 5)  # unit 3 (0.2 +- 0.1) and 4 miss
    table.write_text("chainage_from_m,degree\n12032.5,0\n")
    result = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "column chainage_to_m missing" in result.stderr
