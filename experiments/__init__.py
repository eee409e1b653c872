"""experiments: the papers' scenarios, controller comparisons, sweeps, figures and the CLI."""
