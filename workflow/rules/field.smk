# The field study (snakemake --cores 2 field): per scenario and realisation a truth model
# (the estimator's model with the scenario's `truth:` entries, track scatter seeded by the
# realisation), a random damage pattern, the truth pass (with its lead-in), the campaign's
# record of it (cmdea measure), the estimates of the nominal belief, and then detection
# metrics over the realisations, the summary table and the figures. Every file lies below
# results/field/; the paper's study is untouched.

import json
import shlex

FIELD = config["field"]
FIELD_DIR = f"{RESULTS}/field"
FIELD_SCENARIOS = FIELD["scenarios"]
FIELD_RUN = list(FIELD["select"] or FIELD_SCENARIOS)
REALISATIONS = list(
    range(FIELD["first_realisation"], FIELD["first_realisation"] + FIELD["realisations"])
)


def field_seed(realisation, stream: str) -> int:
    """The seed of one random draw of a realisation: each draw its own integer, so that no two
    draws of the package (which seeds numpy Generators with the integer) share a stream."""
    return 10 * int(realisation) + {"profile": 0, "scatter": 1, "measure": 2, "damage": 3}[stream]


def field_estimator_model(name: str) -> str:
    return FIELD_SCENARIOS[name].get("estimator_model") or FIELD["estimator_model"] or MODEL_CONFIG


def field_methods(name: str) -> list[str]:
    chosen = FIELD_SCENARIOS[name].get("methods", FIELD["methods"])
    return [m for m in METHOD_ORDER if m in chosen]


def field_measure(name: str) -> dict:
    """The scenario's cmdea measure options over the study's, a null dropping one."""
    options = {**FIELD["measure"], **FIELD_SCENARIOS[name].get("measure", {})}
    return {k: v for k, v in options.items() if v is not None}


def _check_field() -> None:
    """Cross-references of the field section; a WorkflowError names the key."""
    for key, names in (("field.select", FIELD_RUN), ("field.figures.pod", FIELD["figures"]["pod"]),
                       ("field.figures.reference", [FIELD["figures"]["reference"]]),
                       ("field.figures.estimate.scenario",
                        [FIELD["figures"]["estimate"]["scenario"]])):
        for name in names:
            if name not in FIELD_SCENARIOS:
                raise WorkflowError(f"{key}: {name!r} is not a field scenario "
                                    f"(field.scenarios: {', '.join(FIELD_SCENARIOS)})")
    for name in FIELD_SCENARIOS:
        path = field_estimator_model(name)
        if not Path(path).is_file():
            raise WorkflowError(f"field.scenarios.{name}.estimator_model: {path} does not exist")
    low, high = FIELD["damage"]["degree"]
    if low > high:
        raise WorkflowError(f"field.damage.degree: [{low}, {high}] is not an interval")
    for key in ("count", "length_units"):
        low, high = FIELD["damage"][key]
        if low > high:
            raise WorkflowError(f"field.damage.{key}: [{low}, {high}] is not an interval")


_check_field()


def _field_n_estimated() -> int:
    """Estimated units of the track (the truth has the estimator model's geometry)."""
    from cmdea.config import load_config, model_parameters

    return model_parameters(load_config(MODEL_CONFIG)).geometry.n_estimated


def _field_unit_length() -> float:
    from cmdea.config import load_config, model_parameters

    return model_parameters(load_config(MODEL_CONFIG)).geometry.unit_length


wildcard_constraints:
    fscenario=_alternatives(FIELD_SCENARIOS),
    realisation=r"\d+",


# ---------------------------------------------------------------------------------- file names
def field_file(kind: str, name: str, realisation, ext: str = "h5") -> str:
    return f"{FIELD_DIR}/{kind}/{name}_r{realisation}.{ext}"


def field_estimate(name: str, method: str, realisation) -> str:
    return f"{FIELD_DIR}/estimate/{name}/{method}_r{realisation}.h5"


def field_metrics(name: str, method: str) -> str:
    return f"{FIELD_DIR}/metrics/{name}/{method}.json"


FIELD_FIGURES = [f"{FIELD_DIR}/figures/{n}.{ext}" for n in ("mismatch", "pod", "estimate")
                 for ext in ("png", "pdf")]


def field_targets() -> list[str]:
    return [f"{FIELD_DIR}/summary.csv", f"{FIELD_DIR}/summary.md", f"{FIELD_DIR}/pod.csv",
            *FIELD_FIGURES]


# -------------------------------------------------------------------------------------- rules
rule field:
    """The whole field study: summary table, POD table and figures."""
    localrule: True
    input:
        field_targets(),


rule field_damage:
    """The random damage pattern of one realisation (shared by every scenario)."""
    input:
        **script_inputs("field_damage.py"),
    output:
        record=f"{FIELD_DIR}/damage/r{{realisation}}.json",
        spec=f"{FIELD_DIR}/damage/r{{realisation}}.txt",
    log:
        f"{FIELD_DIR}/logs/damage/r{{realisation}}.log",
    params:
        seed=lambda w: field_seed(w.realisation, "damage"),
        units=_field_n_estimated(),
        defects=" ".join(map(str, FIELD["damage"]["count"])),
        length=" ".join(map(str, FIELD["damage"]["length_units"])),
        degree=" ".join(map(str, FIELD["damage"]["degree"])),
        gap=FIELD["damage"]["gap_units"],
    shell:
        "python {input.script} --seed {params.seed} --units {params.units}"
        " --count {params.defects} --length-units {params.length} --degree {params.degree}"
        " --gap-units {params.gap} -o {output.record} --spec {output.spec} > {log} 2>&1"


rule field_truth:
    """The truth model file of a scenario and realisation: the estimator's model with the
    scenario's truth entries and the realisation's scatter seed."""
    input:
        model=lambda w: field_estimator_model(w.fscenario),
        defaults=DEFAULT_MODEL,
        **script_inputs("field_truth.py"),
    output:
        field_file("truth", "{fscenario}", "{realisation}", "yaml"),
    log:
        f"{FIELD_DIR}/logs/truth/{{fscenario}}_r{{realisation}}.log",
    params:
        truth=lambda w: shlex.quote(json.dumps(FIELD_SCENARIOS[w.fscenario].get("truth", {}))),
        seed=lambda w: field_seed(w.realisation, "scatter"),
    shell:
        "python {input.script} --model {input.model} --truth {params.truth}"
        " --scatter-seed {params.seed} --scenario {wildcards.fscenario} -o {output} > {log} 2>&1"


rule field_simulate:
    """The truth pass: the truth model over the realisation's damage and rail profile, the
    train running from its lead-in."""
    input:
        truth=field_file("truth", "{fscenario}", "{realisation}", "yaml"),
        damage=f"{FIELD_DIR}/damage/r{{realisation}}.txt",
        defaults=DEFAULT_MODEL,
    output:
        field_file("simulate", "{fscenario}", "{realisation}"),
    log:
        f"{FIELD_DIR}/logs/simulate/{{fscenario}}_r{{realisation}}.log",
    benchmark:
        f"{FIELD_DIR}/benchmarks/simulate/{{fscenario}}_r{{realisation}}.tsv"
    threads: 1
    resources:
        mem_mb=RESOURCES["simulate"]["mem_mb"],
        runtime=RESOURCES["simulate"]["runtime"],
    params:
        speed=FIELD["speed_kmh"],
        spectrum=FIELD["spectrum"],
        seed=lambda w: field_seed(w.realisation, "profile"),
        lead_in=lambda w: FIELD_SCENARIOS[w.fscenario].get("lead_in_m", 0),
    shell:
        "cmdea simulate --config {input.truth} --speed {params.speed}"
        " --spectrum {params.spectrum} --seed {params.seed} --lead-in-m {params.lead_in}"
        " --damage \"$(cat {input.damage})\" -o {output} > {log} 2>&1"


def _measure_options(wildcards) -> str:
    return " ".join(f"--{k.replace('_', '-')} {v}" for k, v in field_measure(wildcards.fscenario)
                    .items())


rule field_measure:
    """The campaign's record of the truth pass (sensor, odometer, recording car); the truth
    kept in /truth."""
    input:
        field_file("simulate", "{fscenario}", "{realisation}"),
    output:
        field_file("measure", "{fscenario}", "{realisation}"),
    log:
        f"{FIELD_DIR}/logs/measure/{{fscenario}}_r{{realisation}}.log",
    benchmark:
        f"{FIELD_DIR}/benchmarks/measure/{{fscenario}}_r{{realisation}}.tsv"
    threads: 1
    resources:
        mem_mb=RESOURCES["noise"]["mem_mb"],
        runtime=RESOURCES["noise"]["runtime"],
    params:
        options=_measure_options,
        seed=lambda w: field_seed(w.realisation, "measure"),
    shell:
        "cmdea measure {input} {params.options} --seed {params.seed} -o {output} > {log} 2>&1"


def _field_estimate_inputs(wildcards) -> dict:
    out = {"measured": field_file("measure", wildcards.fscenario, wildcards.realisation),
           "model": field_estimator_model(wildcards.fscenario), "defaults": DEFAULT_MODEL}
    if wildcards.method == "refined" and "improved" in field_methods(wildcards.fscenario):
        out["start"] = field_estimate(wildcards.fscenario, "improved", wildcards.realisation)
    return out


rule field_estimate:
    """An estimator with its (nominal) model on the campaign's record; the refined one starts
    from the improved estimate of the same realisation."""
    input:
        unpack(_field_estimate_inputs),
    output:
        f"{FIELD_DIR}/estimate/{{fscenario}}/{{method}}_r{{realisation}}.h5",
    log:
        f"{FIELD_DIR}/logs/estimate/{{fscenario}}/{{method}}_r{{realisation}}.log",
    benchmark:
        f"{FIELD_DIR}/benchmarks/estimate/{{fscenario}}/{{method}}_r{{realisation}}.tsv"
    threads: 1
    resources:
        mem_mb=RESOURCES["estimate"]["mem_mb"],
        runtime=RESOURCES["estimate"]["runtime"],
    params:
        generations=(
            f"--generations {config['ga']['generations']}"
            if config["ga"]["generations"] is not None
            else ""
        ),
        start=lambda w, input: f"--start {input.start}" if "start" in input.keys() else "",
        threshold=config["detection_threshold"],
    shell:
        "cmdea estimate {input.measured} --config {input.model} --method {wildcards.method}"
        " --seed {wildcards.realisation} {params.generations} {params.start}"
        " --threshold {params.threshold} --quiet -o {output} > {log} 2>&1"


def _field_metrics_inputs(wildcards) -> dict:
    name, method = wildcards.fscenario, wildcards.method
    out = {"estimates": [field_estimate(name, method, r) for r in REALISATIONS],
           **script_inputs("field_metrics.py")}
    if method == "refined" and "improved" in field_methods(name):
        out["starts"] = [field_estimate(name, "improved", r) for r in REALISATIONS]
    return out


rule field_metrics:
    """Detection metrics of one scenario and method, per realisation."""
    input:
        unpack(_field_metrics_inputs),
    output:
        f"{FIELD_DIR}/metrics/{{fscenario}}/{{method}}.json",
    log:
        f"{FIELD_DIR}/logs/metrics/{{fscenario}}/{{method}}.log",
    params:
        threshold=config["detection_threshold"],
        unit_length=_field_unit_length(),
        starts=lambda w, input: (
            f"--starts {' '.join(input.starts)}" if "starts" in input.keys() else ""
        ),
    shell:
        "python {input.script} --scenario {wildcards.fscenario} --method {wildcards.method}"
        " --threshold {params.threshold} --unit-length-m {params.unit_length} {params.starts}"
        " -o {output} -- {input.estimates} > {log} 2>&1"


rule field_summary:
    """results/field/summary.csv and .md (scenario x method over the realisations) and the
    pooled POD table."""
    input:
        metrics=[field_metrics(n, m) for n in FIELD_RUN for m in field_methods(n)],
        **script_inputs("field_summary.py"),
    output:
        csv=report(f"{FIELD_DIR}/summary.csv", category="Field study",
                   labels={"table": "field summary"}),
        md=f"{FIELD_DIR}/summary.md",
        pod=f"{FIELD_DIR}/pod.csv",
    log:
        f"{FIELD_DIR}/logs/summary.log",
    params:
        quantiles=" ".join(map(str, FIELD["quantiles"])),
        bins=" ".join(map(str, FIELD["pod_bins"])),
        descriptions=shlex.quote(json.dumps(
            {n: FIELD_SCENARIOS[n].get("description", n) for n in FIELD_RUN})),
    shell:
        "python {input.script} {input.metrics} --quantiles {params.quantiles}"
        " --pod-bins {params.bins} --descriptions {params.descriptions}"
        " --csv {output.csv} --md {output.md} --pod {output.pod} > {log} 2>&1"


rule field_figures:
    """E and false alarms against each mismatch per method; POD curves; one estimate over the
    truth with the truth's scatter fields beneath."""
    input:
        summary=f"{FIELD_DIR}/summary.csv",
        pod=f"{FIELD_DIR}/pod.csv",
        estimate=field_estimate(FIELD["figures"]["estimate"]["scenario"],
                                FIELD["figures"]["estimate"]["method"], REALISATIONS[0]),
        measured=field_file("measure", FIELD["figures"]["estimate"]["scenario"],
                            REALISATIONS[0]),
        **script_inputs("plot_field.py"),
    output:
        FIELD_FIGURES,
    log:
        f"{FIELD_DIR}/logs/figures.log",
    params:
        mismatch=shlex.quote(json.dumps(
            {n: FIELD_SCENARIOS[n]["mismatch"] for n in FIELD_RUN
             if "mismatch" in FIELD_SCENARIOS[n]})),
        reference=FIELD["figures"]["reference"],
        pod=",".join(n for n in FIELD["figures"]["pod"] if n in FIELD_RUN),
        threshold=config["detection_threshold"],
        outdir=f"{FIELD_DIR}/figures",
    shell:
        "python {input.script} --summary {input.summary} --pod {input.pod}"
        " --mismatch {params.mismatch} --reference {params.reference} --pod-scenarios"
        " '{params.pod}' --estimate {input.estimate} --measured {input.measured}"
        " --threshold {params.threshold} --outdir {params.outdir} > {log} 2>&1"
