"""The paper's studies: scenario files, outcome rules, report, plots, sweeps and the CLI."""
