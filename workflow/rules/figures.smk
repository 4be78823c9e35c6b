# The paper's figures (PNG for the report, PDF for print) and one estimate-against-truth figure
# per scenario and method. Each plot shows the median-E run of the GA seeds.


rule fig4_signal:
    """Paper Fig. 4: the simulated ('measured') front-wheel acceleration."""
    input:
        measured=f"{RESULTS}/simulate/{config['figures']['signal']}.h5",
        **script_inputs("plot_signal.py"),
    output:
        png=report(
            f"{RESULTS}/figures/fig4.png",
            caption="../report/fig4.rst",
            category="Paper figures",
            labels={"figure": "Fig. 4", "content": "measured signal"},
        ),
        pdf=f"{RESULTS}/figures/fig4.pdf",
    log:
        f"{RESULTS}/logs/figures/fig4.log",
    params:
        threshold=config["detection_threshold"],
    shell:
        "python {input.script} {input.measured} --threshold {params.threshold}"
        " -o {output.png} {output.pdf} > {log} 2>&1"


rule fig5_effect_index:
    """Paper Fig. 5: effect index of one disengaged unit on its preceding units."""
    input:
        effect=f"{RESULTS}/effect/{config['figures']['signal']}.h5",
        **script_inputs("plot_effect_index.py"),
    output:
        png=report(
            f"{RESULTS}/figures/fig5.png",
            caption="../report/fig5.rst",
            category="Paper figures",
            labels={"figure": "Fig. 5", "content": "effect index"},
        ),
        pdf=f"{RESULTS}/figures/fig5.pdf",
    log:
        f"{RESULTS}/logs/figures/fig5.log",
    shell:
        "python {input.script} {input.effect} -o {output.png} {output.pdf} > {log} 2>&1"


rule fig7a_convergence:
    """Paper Fig. 7a: best objective per generation in the phases of the damaged units."""
    input:
        unpack(lambda w: median_inputs([CONVERGENCE_FIGURES[w.figure]])),
        **script_inputs("plot_convergence.py"),
    output:
        png=report(
            f"{RESULTS}/figures/{{figure}}.png",
            caption="../report/fig7a.rst",
            category="Paper figures",
            labels={"figure": "{figure}", "content": "GA convergence"},
        ),
        pdf=f"{RESULTS}/figures/{{figure}}.pdf",
    log:
        f"{RESULTS}/logs/figures/{{figure}}.log",
    wildcard_constraints:
        figure=_alternatives(CONVERGENCE_FIGURES),
    params:
        threshold=config["detection_threshold"],
    shell:
        "python {input.script} {input.metrics} --threshold {params.threshold}"
        " -o {output.png} {output.pdf} > {log} 2>&1"


rule estimate_figure:
    """Paper Fig. 7b, 8, 9 and 10: estimated against actual disengagement degree per unit,
    one panel per scenario (and the same for the refined estimator and the regular GA)."""
    input:
        unpack(
            lambda w: median_inputs(
                [(n, ESTIMATE_FIGURES[w.figure][1]) for n in ESTIMATE_FIGURES[w.figure][0]]
            )
        ),
        **script_inputs("plot_estimates.py"),
    output:
        png=report(
            f"{RESULTS}/figures/{{figure}}.png",
            caption="../report/estimates.rst",
            category="Paper figures",
            labels={"figure": "{figure}", "content": "estimate against truth"},
        ),
        pdf=f"{RESULTS}/figures/{{figure}}.pdf",
    log:
        f"{RESULTS}/logs/figures/{{figure}}.log",
    wildcard_constraints:
        figure=_alternatives(ESTIMATE_FIGURES),
    params:
        method=lambda w: ESTIMATE_FIGURES[w.figure][1],
        scenarios=lambda w: ",".join(ESTIMATE_FIGURES[w.figure][0]),
    shell:
        "python {input.script} {input.metrics} -o {output.png} {output.pdf} > {log} 2>&1"


rule scenario_figure:
    """Estimated against actual degree per unit of one scenario and method."""
    input:
        unpack(lambda w: median_inputs([(w.scenario, w.method)])),
        **script_inputs("plot_estimates.py"),
    output:
        report(
            f"{RESULTS}/figures/scenarios/{{scenario}}_{{method}}.png",
            caption="../report/scenario.rst",
            category="Scenarios",
            subcategory="{scenario}",
            labels={"scenario": "{scenario}", "method": "{method}"},
        ),
    log:
        f"{RESULTS}/logs/figures/scenarios/{{scenario}}_{{method}}.log",
    params:
        description=lambda w: SCENARIOS[w.scenario].get("description", w.scenario),
    shell:
        "python {input.script} {input.metrics} -o {output} > {log} 2>&1"
