"""fig3: reproduce Fig. 3 of Nunez-Varela et al. (SAB 2012) on the real graph, and test its findings.

The command and what it writes: :mod:`.cli` (``fig3 --help``). A module a job:
:mod:`.rows` (a results file's rows, the conditions of their cells, the record's condition
defaults), :mod:`.panels` (the strategies' lines, the catalogue of panels, the sweep's plan),
:mod:`.summary` (mean and CI per cell), :mod:`.plots`, :mod:`.verdicts` (the statistics of
the report: tests, verdict rule, comparisons, trends), :mod:`.findings` (report.md),
:mod:`.cli` and :mod:`.rtf_check` (``fig3 rtf-check``). Every name is re-exported here:
``from gaze_experiments import fig3; fig3.make_panels(...)``.
"""
from gaze_common.vocabulary import ORACLE, PAPER_STRATEGIES
from gaze_experiments.conditions import make_conditions
from gaze_experiments.fig3.cli import backend_options, cmd_panels, main, parse_args, report
from gaze_experiments.fig3.findings import (
    METHODS,
    extra_panels,
    finding1,
    finding2,
    finding5,
    finding34,
    findings_report,
    new_strategies,
    oracle_gaps,
)
from gaze_experiments.fig3.panels import (
    BASELINES,
    CATALOGUE,
    FIXED_DT,
    FOVS_C,
    KNOWN_STRATEGIES,
    NEW_STRATEGIES,
    ORACLE_TRIALS,
    PAPER_LENGTH,
    PAPER_PANELS,
    STRATEGY_STYLE,
    THRESHOLDS_A,
    XLABEL,
    Panel,
    label,
    make_panels,
    parse_strategies,
    parse_targets,
    pick_values,
    planned_trials,
    report_strategies,
    series_label,
    series_of,
    sweep_plan,
    variant_label,
)
from gaze_experiments.fig3.plots import plot_panels, y_top
from gaze_experiments.fig3.rows import (
    DEFAULTS_FILE,
    EXTRA_CHOICES,
    EXTRA_DEFAULTS,
    REQUIRED_COLUMNS,
    Cells,
    Cond,
    base_values,
    check_extras,
    extra_choices,
    extra_defaults,
    load_defaults,
    load_rows,
    make_cond,
    merge_rows,
    row_cond,
)
from gaze_experiments.fig3.rtf_check import cmd_rtf_check, seed_agreement
from gaze_experiments.fig3.summary import (
    SUMMARY_COLUMNS,
    panel_heading,
    summarise,
    summary_markdown,
    write_summary_csv,
)
from gaze_experiments.fig3.verdicts import (
    VERDICT_RULE,
    Outcome,
    Verdict,
    _diff_cell,
    _trend_cell,
    gap_trend,
    level_trend,
    outcome_of_comparison,
    outcome_of_trend,
    paired,
    verdict,
    with_holm,
)
from gaze_experiments.provenance import RUN_LOG_COLUMNS, append_run_log, code_version

__all__ = [
    # borrowed names the tests and eye_hand read here
    "ORACLE", "PAPER_STRATEGIES", "make_conditions", "RUN_LOG_COLUMNS", "append_run_log", "code_version",
    # cli, rtf_check
    "backend_options", "cmd_panels", "main", "parse_args", "report", "cmd_rtf_check", "seed_agreement",
    # findings
    "METHODS", "extra_panels", "finding1", "finding2", "finding34", "finding5", "findings_report",
    "new_strategies", "oracle_gaps",
    # panels
    "BASELINES", "CATALOGUE", "FIXED_DT", "FOVS_C", "KNOWN_STRATEGIES", "NEW_STRATEGIES", "ORACLE_TRIALS",
    "PAPER_LENGTH", "PAPER_PANELS", "STRATEGY_STYLE", "THRESHOLDS_A", "XLABEL", "Panel", "label", "make_panels",
    "parse_strategies", "parse_targets", "pick_values", "planned_trials", "report_strategies", "series_label",
    "series_of", "sweep_plan", "variant_label",
    # plots
    "plot_panels", "y_top",
    # rows
    "DEFAULTS_FILE", "EXTRA_CHOICES", "EXTRA_DEFAULTS", "REQUIRED_COLUMNS", "Cells", "Cond", "base_values",
    "check_extras", "extra_choices", "extra_defaults", "load_defaults", "load_rows", "make_cond", "merge_rows",
    "row_cond",
    # summary
    "SUMMARY_COLUMNS", "panel_heading", "summarise", "summary_markdown", "write_summary_csv",
    # verdicts
    "VERDICT_RULE", "Outcome", "Verdict", "_diff_cell", "_trend_cell", "gap_trend", "level_trend",
    "outcome_of_comparison", "outcome_of_trend", "paired", "verdict", "with_holm",
]
