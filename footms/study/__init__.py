"""Studies: configs, runner, provenance, statistics, figures, reports, demo."""
