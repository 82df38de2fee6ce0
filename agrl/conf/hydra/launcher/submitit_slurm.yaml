# Slurm through submitit (pip install 'agrl[slurm]'):
#   agrl recipe NAME hydra/launcher=submitit_slurm [hydra.launcher.KEY=VALUE ...]
# Each job of the sweep (one configuration, one seed) is one task of a Slurm job array; the
# command waits for them all. The keys are hydra-submitit-launcher's (its SlurmQueueConf,
# which checks them); the values are agrl's. docs/cluster.md says how to run a recipe so.
defaults:
  - schema/submitit_slurm@_here_  # the plugin's config (agrl.launchers stores it there)
  - _self_

partition: null               # sbatch --partition (null: the cluster's default partition)
timeout_min: 360              # sbatch --time, in minutes; resume=true continues a job that
                              # ran out (docs/cluster.md)
cpus_per_task: 2              # sbatch --cpus-per-task; the recipes pin threads=1 (two jobs on
                              # a 2-core machine): add threads=2 to use both
mem_gb: 4                     # sbatch --mem, GB per node (a 4.8M-step run on `dots` held
                              # about 1 GB)
gpus_per_node: null           # sbatch --gpus-per-node: 1 with device=cuda
array_parallelism: 64         # tasks of the array that run at once (sbatch --array=...%N)
setup: null                   # shell lines of the sbatch script before the job starts, e.g.
                              # ['module load python', 'export AGRL_CACHE_DIR=/shared/cache']
name: agrl-${recipe}          # sbatch --job-name (squeue's NAME column)
max_num_timeout: 0            # requeues of a job that reaches timeout_min, with the same
                              # overrides: set it with resume=true, which continues learning
                              # from its last checkpoint instead of from scratch
# Others, as the plugin sets them: qos, account, comment, constraint, exclude, gres,
# cpus_per_gpu, gpus_per_task, mem_per_gpu, mem_per_cpu (sbatch's options of those names),
# additional_parameters ({mail-type: END, ...}: any other sbatch option), nodes: 1,
# tasks_per_node: 1, signal_delay_s: 120 (the warning signal before the time limit),
# stderr_to_stdout: false, submitit_folder: ${hydra.sweep.dir}/.submitit/%j (the jobs'
# scripts, logs and pickles).
