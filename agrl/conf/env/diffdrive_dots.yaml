# The differential-drive robot on the `dots` map: diffdrive.yaml as it is.
defaults:
  - diffdrive
  - _self_
