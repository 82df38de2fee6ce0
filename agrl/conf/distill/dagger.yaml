# DAgger distillation of the waypoint agent (learned policy + archive planner) into a policy
# given only the target's code (`agrl distill`, agrl/distill.py; not in the paper).
defaults:
  - base_dagger  # the schema (agrl/conf/schema.py): types and choices checked
  - _self_
iterations: 30                 # DAgger rounds: collect, label, train, evaluate
num_envs: 256                  # robots per round, one episode each toward goals from the prior
beta_decay: 0.5                # round k acts as the teacher with probability beta_decay ** k
steps_per_iteration: 3000      # Adam steps on all labels so far, per round
batch_size: 1024               # labels per Adam step
lr: 1.0e-3                     # Adam learning rate
hidden: [256, 256, 256]        # the student's MLP widths (the teacher's actor: learn.actor_hidden)
target_clip: 3.0               # teacher pre-tanh actions clipped to +-this (tanh(3) = 0.995)
teacher: replan                # the teacher's waypoint: replan: one spacing ahead on the path from
                               # the current state, re-planned every step | track: the current one
                               # of a path planned at the episode's start (agrl.modules.WaypointFollower)
replan_distance: 40.0          # track: a robot this far from its waypoint gets a new plan (units)
start: fixed                   # rollouts from the env's start pose (fixed, where evaluation
                               # starts) | from the archive's states (archive)
