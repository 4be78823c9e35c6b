"""The check that a run through profiles/slurm ran its jobs as SLURM jobs
(tests/slurm/check_slurm_run.py), on a made-up log and job record. The run itself on a real
SLURM is tests/slurm/ci-study, which .ci/run calls."""

import importlib.util
from pathlib import Path

import pytest

_PATH = Path(__file__).parent / "slurm" / "check_slurm_run.py"
_spec = importlib.util.spec_from_file_location("check_slurm_run", _PATH)
check_slurm_run = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(check_slurm_run)

RUN = "a3c5a0c7-7459-4533-8db3-023f5ebfba80"
LOG = f"""SLURM run ID: {RUN}
[Mon Dec 14 02:33:17 2026]
rule estimate:
    jobid: 26
Job 26 has been submitted with SLURM jobid 6 (log: /w/.snakemake/slurm_logs/rule_estimate/german_improved_1/6.log).
Job ea665606-47cf has been submitted with SLURM jobid 3 (log: /w/.snakemake/slurm_logs/group_signal_irregularity_simulate/3.log).
localrule all:
"""  # noqa: E501


def _record(job: str, state: str, name: str = RUN) -> str:
    return (f"JobId={job} UserId=root(0) Name={name} JobState={state} Partition=local "
            "StartTime=2026-12-14T02:36:34 EndTime=2026-12-14T02:37:28 NodeList=vm")


def _write(tmp_path: Path, *records: str) -> Path:
    path = tmp_path / "jobcomp.txt"
    path.write_text("\n".join(records) + "\n")
    return path


def test_completed_slurm_jobs_pass(tmp_path, capsys):
    log = tmp_path / "run.log"
    log.write_text(LOG)
    jobcomp = _write(tmp_path, _record("3", "COMPLETED"), _record("6", "COMPLETED"))
    assert check_slurm_run.main([str(log), "--jobcomp", str(jobcomp)]) == 0
    out = capsys.readouterr().out
    assert "2 SLURM jobs" in out and "rule_estimate" in out and "group_signal" in out


@pytest.mark.parametrize(
    ("records", "cancelled", "message"),
    [
        ((_record("3", "COMPLETED"),), 0, "not in SLURM's record"),
        ((_record("3", "COMPLETED"), _record("6", "COMPLETED", "other")), 0, "is named"),
        ((_record("3", "COMPLETED"), _record("6", "CANCELLED")), 0, "ended CANCELLED"),
        ((_record("3", "COMPLETED"), _record("6", "COMPLETED")), 1, "1 expected"),
    ],
)
def test_missing_foreign_or_failed_jobs_fail(tmp_path, capsys, records, cancelled, message):
    log = tmp_path / "run.log"
    log.write_text(LOG)
    args = [str(log), "--jobcomp", str(_write(tmp_path, *records))]
    assert check_slurm_run.main(args + ["--cancelled", str(cancelled)]) == 1
    assert message in capsys.readouterr().err


def test_a_cancellation_on_purpose_passes(tmp_path):
    log = tmp_path / "run.log"
    log.write_text(LOG)
    jobcomp = _write(tmp_path, _record("3", "COMPLETED"), _record("6", "CANCELLED"))
    assert check_slurm_run.main([str(log), "--jobcomp", str(jobcomp), "--cancelled", "1"]) == 0


def test_a_rule_run_on_this_host_fails(tmp_path, capsys):
    log = tmp_path / "run.log"
    log.write_text(LOG + "localrule estimate:\n")
    jobcomp = _write(tmp_path, _record("3", "COMPLETED"), _record("6", "COMPLETED"))
    assert check_slurm_run.main([str(log), "--jobcomp", str(jobcomp)]) == 1
    assert "ran on this host" in capsys.readouterr().err


def test_a_log_without_the_slurm_executor_fails(tmp_path, capsys):
    log = tmp_path / "run.log"
    log.write_text("Building DAG of jobs...\nlocalrule all:\n")
    assert check_slurm_run.main([str(log), "--jobcomp", str(_write(tmp_path))]) == 1
    assert "did not use the SLURM executor" in capsys.readouterr().err


SEGMENTS_LOG = f"""SLURM run ID: {RUN}
Job 4 has been submitted with SLURM jobid 11 (log: /w/.snakemake/slurm_logs/rule_line_estimate/2027-03_000/11.log).
Job 5 has been submitted with SLURM jobid 12 (log: /w/.snakemake/slurm_logs/rule_line_estimate/2027-03_001/12.log).
localrule line:
"""  # noqa: E501


def _span(job: str, start: str, end: str) -> str:
    return (f"JobId={job} UserId=root(0) Name={RUN} JobState=COMPLETED Partition=local "
            f"StartTime=2026-12-14T02:{start} EndTime=2026-12-14T02:{end} NodeList=vm")


@pytest.mark.parametrize(
    ("second", "status"),
    [(("36:50", "37:40"), 0),   # overlapping: side by side
     (("37:28", "38:10"), 1),   # starts as the first ends: one after the other
     (("38:00", "38:30"), 1)],
)
def test_segments_must_run_side_by_side(tmp_path, capsys, second, status):
    log = tmp_path / "run.log"
    log.write_text(SEGMENTS_LOG)
    jobcomp = _write(tmp_path, _span("11", "36:34", "37:28"), _span("12", *second))
    args = [str(log), "--jobcomp", str(jobcomp), "--concurrent", "rule_line_estimate:2"]
    assert check_slurm_run.main(args) == status
    if status:
        assert "at the same time, 2 expected" in capsys.readouterr().err


def test_concurrent_needs_rule_and_count(tmp_path):
    log = tmp_path / "run.log"
    log.write_text(SEGMENTS_LOG)
    jobcomp = _write(tmp_path, _span("11", "36:34", "37:28"))
    assert check_slurm_run.main([str(log), "--jobcomp", str(jobcomp),
                                 "--concurrent", "rule_line_estimate"]) == 2
