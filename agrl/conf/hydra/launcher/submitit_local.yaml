# Submitit on the local machine, without a scheduler (pip install 'agrl[slurm]'):
#   agrl recipe NAME hydra/launcher=submitit_local [hydra.launcher.KEY=VALUE ...]
# Each job of the sweep is a process of its own, pickled, started and collected by submitit as
# on Slurm: a way to try a sweep before submitting it. Every job starts at once (submitit
# has no limit here), so keep a sweep to the machine's cores. The keys are
# hydra-submitit-launcher's (its LocalQueueConf, which checks them); the values are agrl's.
defaults:
  - schema/submitit_local@_here_  # the plugin's config (agrl.launchers stores it there)
  - _self_

timeout_min: 360              # a job still running after this many minutes is killed
gpus_per_node: null           # GPUs each job sees (CUDA_VISIBLE_DEVICES): 1 with device=cuda
name: agrl-${recipe}
# Others, as the plugin sets them: tasks_per_node: 1, nodes: 1 (no other value locally),
# stderr_to_stdout: false, submitit_folder: ${hydra.sweep.dir}/.submitit/%j (the jobs'
# logs and pickles); cpus_per_task and mem_gb are accepted and ignored locally.
