# Random walk from the start: Go-Explore without the return (the comparison baseline).
defaults:
  - go_explore
  - _self_
selection: start
