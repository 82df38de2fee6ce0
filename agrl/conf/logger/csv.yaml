# TorchRL's CSVLogger: one file per metric under run_dir/logs/scalars/ (needs nothing).
backend: csv
