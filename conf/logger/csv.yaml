# TorchRL CSVLogger: every logged scalar under <run dir>/logs/ (metrics.csv is always written).
name: csv
