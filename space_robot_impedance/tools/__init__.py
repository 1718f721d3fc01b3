"""The command-line tools: ``run_scenarios``, ``stability_report``, ``envelope_report``,
``plot_figures``, ``bag_reindex``."""
