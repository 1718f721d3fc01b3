"""The command-line tools: ``run_scenarios``, ``stability_report``, ``plot_figures``."""
