# No metric stream (metrics.csv and the figures are still written).
defaults:
  - base_logger  # the schema (agrl/conf/schema.py): types and choices checked
  - _self_
backend: none
