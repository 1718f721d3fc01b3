"""Recorded runs: the launch plan shared by the runner and the launch file
(:mod:`.scenario_launch`), reading and judging a bag (:mod:`.bag_analysis`), and the
progress display (:mod:`.progress`)."""
