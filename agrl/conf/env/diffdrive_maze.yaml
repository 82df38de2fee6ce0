# The differential-drive robot on the `maze` map: diffdrive.yaml with this map's start, episode
# length and sample count.
defaults:
  - diffdrive
  - _self_
map: maze
start: [510.0, 100.0, 0.0]
max_steps: 130
uniform_states: 386            # AGRL-'s sample count: the size of the original maze archive
train_start: fixed             # learning: episodes start from the start pose (learn.start)
