# No dashboard logger; metrics.csv in the run folder is always written.
name: none
