# AGRL- (the paper's baseline): states uniform over the env's state box, no interaction, so
# obstacles and constraints are ignored on purpose.
defaults:
  - base_uniform  # the schema (agrl/conf/schema.py): types and choices checked
  - _self_
kind: uniform
num_states: ${env.uniform_states}  # how many states (the original: the Go-Explore archive size)
num_envs: 1                    # the env is only asked for its state box
cell: ${env.cell}
