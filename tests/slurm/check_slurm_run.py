"""Check that a Snakemake run through profiles/slurm ran its jobs as SLURM jobs.

    python tests/slurm/check_slurm_run.py SNAKEMAKE.log... --jobcomp JOBCOMP.txt
        [--cancelled N] [--concurrent RULE:N]

SNAKEMAKE.log is Snakemake's output of a run (or of a run and its resumption, several
files); JOBCOMP.txt is SLURM's record of finished jobs (JobCompType=jobcomp/filetxt, as
tests/slurm/local-cluster writes it). Every job the executor says it submitted ("Job J has
been submitted with SLURM jobid S") must be in the record under the run's SLURM job name
(the "SLURM run ID"), and must have COMPLETED, except N that were CANCELLED (a test that
cancels jobs on purpose); no rule but the target rules may run on this host. Prints, per
rule or group, how many SLURM jobs ran and their run times as SLURM measured them
(EndTime - StartTime). With --concurrent rule_line_estimate:2, at least 2 of that rule's
(or group's) SLURM jobs must have run at the same time (their StartTime-EndTime spans
overlapping by at least a second): the jobs ran side by side, not one after another.

Exit status: 0 all pass, 1 a check failed, 2 unreadable input.
"""

from __future__ import annotations

import argparse
import re
import statistics
import sys
from collections import defaultdict
from datetime import datetime
from pathlib import Path

RUN_ID = re.compile(r"^SLURM run ID: (\S+)$", re.M)
SUBMITTED = re.compile(
    r"^Job (\S+) has been submitted with SLURM jobid (\d+) \(log: (\S+)\)\.$", re.M
)
LOCAL = re.compile(r"^\s*localrule (\S+):$", re.M)
# the workflow's target rules, which run no command
TARGET_RULES = re.compile(r"all|scenario_\w+|line")


def submissions(text: str) -> tuple[list[str], list[tuple[str, str, str]]]:
    """(SLURM run IDs, [(Snakemake job id, SLURM job id, rule or group)]) of one log."""
    jobs = []
    for job, slurm_id, log in SUBMITTED.findall(text):
        # .snakemake/slurm_logs/rule_estimate/<wildcards>/<id>.log, group_signal_<rules>/...
        part = next((p for p in Path(log).parts if p.startswith(("rule_", "group_"))), "?")
        jobs.append((job, slurm_id, part))
    return RUN_ID.findall(text), jobs


def read_jobcomp(path: Path) -> dict[str, dict[str, str]]:
    """{JobId: {field: value}} from SLURM's jobcomp/filetxt lines (a later line wins)."""
    record = {}
    for line in path.read_text().splitlines():
        fields = dict(f.split("=", 1) for f in line.split() if "=" in f)
        if "JobId" in fields:
            record[fields["JobId"]] = fields
    return record


def run_seconds(fields: dict[str, str]) -> float | None:
    try:
        start = datetime.fromisoformat(fields["StartTime"])
        end = datetime.fromisoformat(fields["EndTime"])
    except (KeyError, ValueError):
        return None
    return (end - start).total_seconds()


def _spans(fields: dict[str, str]) -> tuple[datetime, datetime] | None:
    try:
        return (datetime.fromisoformat(fields["StartTime"]),
                datetime.fromisoformat(fields["EndTime"]))
    except (KeyError, ValueError):
        return None


def most_at_once(spans: list[tuple[datetime, datetime]]) -> int:
    """The most spans running at one time (a span ending as another starts: not together;
    SLURM records whole seconds, so spans must share at least one second)."""
    events = sorted([(start, 1) for start, _ in spans] + [(end, -1) for _, end in spans],
                    key=lambda e: (e[0], e[1]))
    running = most = 0
    for _, step in events:
        running += step
        most = max(most, running)
    return most


def check(logs: list[str], jobcomp: dict[str, dict[str, str]], cancelled: int,
          concurrent: tuple[str, int] | None = None) -> list[str]:
    """The failures (empty when the run passes); prints what ran."""
    failures: list[str] = []
    run_ids: set[str] = set()
    jobs: list[tuple[str, str, str]] = []
    for text in logs:
        ids, submitted = submissions(text)
        run_ids.update(ids)
        jobs += submitted
    if not run_ids:
        failures.append("no 'SLURM run ID' in the log: the run did not use the SLURM executor")
    if not jobs:
        failures.append("the log names no job submitted to SLURM")
    ran_here = sorted({r for t in logs for r in LOCAL.findall(t) if not TARGET_RULES.fullmatch(r)})
    if ran_here:
        failures.append(f"rule(s) {', '.join(ran_here)} ran on this host, not as SLURM jobs")
    states: dict[str, int] = defaultdict(int)
    times: dict[str, list[float]] = defaultdict(list)
    for job, slurm_id, part in jobs:
        fields = jobcomp.get(slurm_id)
        if fields is None:
            failures.append(f"SLURM job {slurm_id} (Snakemake job {job}, {part}) is not in "
                            "SLURM's record of finished jobs")
            continue
        if fields.get("Name") not in run_ids:
            failures.append(f"SLURM job {slurm_id} is named {fields.get('Name')!r}, not after "
                            f"the run ({', '.join(sorted(run_ids))})")
        state = fields.get("JobState", "?")
        states[state] += 1
        if state == "COMPLETED":
            seconds = run_seconds(fields)
            if seconds is not None:
                times[part].append(seconds)
    for state, count in sorted(states.items()):
        if state == "CANCELLED" and count == cancelled:
            continue
        if state != "COMPLETED":
            failures.append(f"{count} SLURM job(s) ended {state}")
    if cancelled and states.get("CANCELLED", 0) != cancelled:
        failures.append(f"{states.get('CANCELLED', 0)} SLURM job(s) CANCELLED, "
                        f"{cancelled} expected")
    if concurrent is not None:
        part, wanted = concurrent
        spans = [span for _, slurm_id, p in jobs if p == part and slurm_id in jobcomp
                 and jobcomp[slurm_id].get("JobState") == "COMPLETED"
                 and (span := _spans(jobcomp[slurm_id])) is not None]
        together = most_at_once(spans)
        print(f"  {part}: at most {together} of its {len(spans)} SLURM jobs at the same time")
        if together < wanted:
            failures.append(f"at most {together} {part} SLURM job(s) ran at the same time, "
                            f"{wanted} expected")
    print(f"{len(jobs)} SLURM jobs of run(s) {', '.join(sorted(run_ids))}: "
          + ", ".join(f"{n} {s}" for s, n in sorted(states.items())))
    for part, values in sorted(times.items()):
        print(f"  {part:45s} {len(values):3d} jobs, run time median "
              f"{statistics.median(values):6.0f} s, max {max(values):6.0f} s")
    return failures


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("logs", nargs="+", type=Path, help="Snakemake's output of the run")
    parser.add_argument("--jobcomp", type=Path, required=True,
                        help="SLURM's jobcomp/filetxt record of finished jobs")
    parser.add_argument("--cancelled", type=int, default=0,
                        help="SLURM jobs cancelled on purpose (default 0)")
    parser.add_argument("--concurrent", metavar="RULE:N",
                        help="at least N SLURM jobs of RULE (rule_NAME or group_NAME) ran at "
                             "the same time")
    args = parser.parse_args(argv)
    concurrent = None
    if args.concurrent is not None:
        part, sep, count = args.concurrent.rpartition(":")
        if not sep or not part or not count.isdigit() or int(count) < 1:
            print(f"check_slurm_run: --concurrent {args.concurrent}: RULE:N expected",
                  file=sys.stderr)
            return 2
        concurrent = (part, int(count))
    try:
        logs = [p.read_text(errors="replace") for p in args.logs]
        jobcomp = read_jobcomp(args.jobcomp)
    except OSError as exc:
        print(f"check_slurm_run: {exc}", file=sys.stderr)
        return 2
    failures = check(logs, jobcomp, args.cancelled, concurrent)
    for line in failures:
        print(f"FAIL: {line}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
