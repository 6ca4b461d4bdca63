"""Studies, statistics, tables, plots, reports and the command line."""
