# The differential-drive robot on the `alley_right` map: diffdrive.yaml with this map's start, episode
# length and sample count.
defaults:
  - diffdrive
  - _self_
map: alley_right
start: [510.0, 100.0, 0.0]
max_steps: 130
uniform_states: 432            # AGRL-'s sample count: the size of the original alley archive
train_start: fixed             # learning: episodes start from the start pose (learn.start)
