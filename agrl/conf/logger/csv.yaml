# TorchRL's CSVLogger: one file per metric under run_dir/logs/scalars/ (needs nothing).
defaults:
  - base_logger  # the schema (agrl/conf/schema.py): types and choices checked
  - _self_
backend: csv
