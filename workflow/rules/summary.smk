# Table 4 and the E of every scenario beside the paper's: one row per scenario and method,
# medians over the GA seeds.


rule summary:
    """results/summary/metrics.csv and the same as a Markdown table."""
    input:
        metrics=[metrics_file(n, m) for n in SCENARIOS for m in methods_of(n)],
        **script_inputs("summarize.py"),
    output:
        csv=report(
            f"{RESULTS}/summary/metrics.csv",
            caption="../report/metrics.rst",
            category="Tables",
            labels={"table": "metrics"},
        ),
        md=f"{RESULTS}/summary/metrics.md",
    log:
        f"{RESULTS}/logs/summary.log",
    shell:
        "python {input.script} {input.metrics} --csv {output.csv} --md {output.md} > {log} 2>&1"
