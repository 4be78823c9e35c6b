# The CMDEA study of Shi et al., Shock and Vibration 2019, 4281514, from one command:
#
#   irregularity sample (spectrum, seed) -> simulated pass (scenario) -> measurement noise
#   (level, seed) -> estimation (method, GA seed) -> metrics -> figures and tables
#
#   snakemake --cores 2                                  # everything (config/config.yaml)
#   snakemake --cores 2 scenario_noise5                  # one scenario
#   snakemake --cores 2 --configfile config/ci.yaml      # the short CI study
#   snakemake --report results/report.html               # every figure with its caption
#   snakemake --cores 2 field                            # the field study (config/field.yaml)
#   snakemake --cores 2 line                             # a line in segments (config/line.yaml)
#
# A --configfile is laid over config/config.yaml (it holds only what differs; a scenario grid
# it gives replaces the default one), --config key=value changes single entries; the result
# is checked against workflow/schemas/config.schema.yaml.

from snakemake.utils import min_version, validate

min_version("9.0")


report: "workflow/report/workflow.rst"


include: "workflow/rules/config.smk"
include: "workflow/rules/common.smk"
include: "workflow/rules/simulate.smk"
include: "workflow/rules/estimate.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/summary.smk"
include: "workflow/rules/field_common.smk"
include: "workflow/rules/field.smk"
include: "workflow/rules/line_common.smk"
include: "workflow/rules/line.smk"


rule all:
    default_target: True
    localrule: True
    input:
        all_targets(),


for _name in SCENARIOS:

    rule:
        name:
            f"scenario_{_name}"
        localrule: True
        input:
            scenario_targets(_name),
