# TorchRL's WandbLogger: config, train/..., eval/..., charts/SPS and the figures, grouped as
# <recipe>/<label> so that the seeds of a configuration form one band in wandb's UI.
defaults:
  - base_wandb  # the schema (agrl/conf/schema.py): types and choices checked
  - _self_
backend: wandb
project: agrl
offline: null                  # null: offline (files in run_dir/wandb) unless a key is
                               # configured (WANDB_API_KEY or `wandb login`); true | false
