"""Reports: figures and tables built from results that runs wrote; nothing here solves."""
