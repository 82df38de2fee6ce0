# Ray (pip install 'agrl[ray]'): each job of the sweep is a Ray task, run where the cluster
# has the CPUs it asks for; the command waits for them all.
#   agrl recipe NAME hydra/launcher=ray hydra.launcher.ray.init.address=HEAD_IP:6379
# The keys are hydra-ray-launcher's (its RayLauncherConf, which checks them); the values are
# agrl's. docs/cluster.md says how to run a recipe so.
defaults:
  - schema/ray@_here_  # the plugin's config (agrl.launchers stores it there)
  - _self_

ray:
  init:                       # keyword arguments of ray.init
    address: null             # an existing cluster: HEAD_IP:PORT (what `ray start --head`
                              # prints), or auto (the cluster of the local node);
                              # null: a new Ray instance on the local machine, for this
                              # command alone
    object_store_memory: null # Ray's default; the plugin would set 75 MB, which ray.init
                              # refuses when it connects to an existing cluster
  remote:                     # keyword arguments of ray.remote: each job's resources
    num_cpus: 2               # CPUs reserved per job: a node runs (its CPUs / num_cpus) jobs
                              # at once; the recipes pin threads=1: add threads=2 to use both
    num_gpus: 0               # 1 with device=cuda
# Others of ray.remote: memory (bytes reserved per job), max_retries (Ray's default 3: a job
# whose worker died runs again in its directory, its finished stages skipped).
