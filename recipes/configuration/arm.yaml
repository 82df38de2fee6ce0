# @package _global_
# The arm's settings for a VAE goal space (experiment arm: its VAE, exp reward and HER), added
# to AGRL and AGRL- in the manipulator recipe ('+configuration=[agrl,arm]').
defaults:
  - override /experiment: arm
