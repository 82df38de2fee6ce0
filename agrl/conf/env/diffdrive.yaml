# The differential-drive robot (agrl.envs.DiffDriveEnv), on the `dots` map unless a map's file
# (diffdrive_maze.yaml, diffdrive_alley.yaml) or the command line sets another:
#   agrl run env=diffdrive env.map=my_map.png env.start=[300,300,0]
# Every key but `name`, `cell`, `uniform_states` and the stage keys from `success_threshold`
# on is a keyword argument of DiffDriveEnv; each is described in docs/configuration.md.
defaults:
  - base_diffdrive  # the schema (agrl/conf/schema.py): types and choices checked
  - _self_
name: diffdrive
map: dots                      # built-in name (dots | maze | alley_right) or an image file
start: [500.0, 500.0, 0.0]     # start pose (x, y, theta)
max_steps: 200                 # episode length (truncation)
substeps: 5                    # kinematic moves per step, each undone on collision
robot_radius: 10.0
wheel_separation: 20.0
max_wheel_speed: 1.0           # wheel travel per move at a command of 1
action: dv                     # dv (the paper's robot: the authors' DV controller):
                               # (turn, speed), a step turns <= 0.79 rad on the spot |
                               # wheels: the (left, right) wheel commands (<= 0.25 rad)
sticky_walls: true              # a move undone on collision keeps the heading too (fastsim's
                               # default, the paper's) | false: it still turns (not in the paper)
lasers: 0                      # range sensors appended to the observation (0: the paper's)
laser_fov: 180.0               # degrees, centred on the heading
laser_range: 100.0             # units
cell:                          # Go-Explore archive rule for this robot (goal features: x, y)
  kind: distance
  threshold: 5.0               # the original datasets keep points >= 5 units apart
uniform_states: 3717           # AGRL-'s sample count (dots: the size of the original archive)
success_threshold: 10.0        # evaluation: a target is reached within 10 units
robot_frame_goal: true         # learning: append the decoded goal in the robot frame to the
                               # observation (not in the paper)
robot_frame_scale: 100.0       # ... divided by this (600, the map size, leaves near goals
                               # within +-0.04 for 25 units, too little for TD3 to tell apart)
train_start: archive           # learning: episodes start from archived states (learn.start)
waypoints:                     # evaluation: also follow waypoints planned through the exploration
                               # archive (agrl.modules.ArchivePlanner; not in the paper;
                               # the eval_waypoints/... metrics). Goal-feature units.
  enabled: true
  link_radius: 8.0             # archive cells closer than this are linked (cells are >= 5 apart)
  spacing: 25.0                # path length between consecutive waypoints
  reach_radius: 15.0           # a waypoint is passed on coming this close
  clearance_radius: 15.0       # a cell's density: its neighbours within this distance ...
  clearance_weight: 5.0        # ... and links through sparse cells (the borders of explored
                               # space, against obstacles) cost 1 + weight (1 - density)^2 times more
